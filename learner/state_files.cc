#include "learner/state_files.h"

#include <sstream>

#include "common/file_util.h"
#include "learner/state_check.h"

namespace mixture::learner {
namespace {

// The bytes of `path`, checked against its entry in `expected` (when that lists files).
StatusOr<std::string> ReadChecked(const std::string& path, const std::string& name,
                                  const std::vector<StateFile>* expected) {
  ASSIGN_OR_RETURN(std::string bytes, ReadFile(path));
  RETURN_IF_ERROR(CheckStateFileBytes(path, name, bytes, expected));
  return bytes;
}

}  // namespace

std::string ShapeText(const torch::Tensor& t) {
  std::ostringstream out;
  out << t.sizes() << " " << t.scalar_type();
  return out.str();
}

StatusOr<torch::Tensor> ReadTensorLike(torch::serialize::InputArchive& ar, const std::string& key,
                                       const torch::Tensor& want, const std::string& name,
                                       const char* whose) {
  torch::Tensor t;
  if (!ar.try_read(key, t)) return DataLossError("no tensor " + name);
  if (!t.defined() || !t.sizes().equals(want.sizes()) || t.scalar_type() != want.scalar_type()) {
    return DataLossError(name + " is " + ShapeText(t) + ", " + whose + " is " + ShapeText(want));
  }
  return t;
}

StatusOr<int64_t> ReadCount(torch::serialize::InputArchive& ar, const std::string& key) {
  torch::Tensor t;
  if (!ar.try_read(key, t)) return DataLossError("no tensor " + key);
  if (t.numel() != 1 || t.scalar_type() != torch::kInt64 || t.item<int64_t>() < 0) {
    return DataLossError(key + " is no count >= 0 (one int64)");
  }
  return t.item<int64_t>();
}

Status WriteArchive(const std::string& dir, const std::string& name,
                    const std::function<void(torch::serialize::OutputArchive&)>& fill,
                    std::vector<StateFile>* files) {
  const std::string path = dir + "/" + name;
  std::string bytes;
  try {
    torch::serialize::OutputArchive ar;
    fill(ar);
    ar.save_to([&bytes](const void* data, size_t size) -> size_t {
      bytes.append(static_cast<const char*>(data), size);
      return size;
    });
  } catch (const c10::Error& e) {
    return InternalError(path + ": cannot serialise: " + e.what_without_backtrace());
  } catch (const std::exception& e) {  // std::bad_alloc
    return InternalError(path + ": cannot serialise: " + e.what());
  }
  Status written = WriteFileAtomically(path, bytes);
  if (!written.ok())
    return Status(written.code(), "cannot write " + path + ": " + written.message());
  if (files != nullptr)
    files->push_back(StateFile{name, bytes.size(), Crc32(bytes.data(), bytes.size())});
  return Status::Ok();
}

Status ReadArchive(const std::string& dir, const std::string& name,
                   const std::vector<StateFile>* expected,
                   const std::function<Status(torch::serialize::InputArchive&)>& use) {
  const std::string path = dir + "/" + name;
  ASSIGN_OR_RETURN(const std::string bytes, ReadChecked(path, name, expected));
  try {
    torch::serialize::InputArchive ar;
    ar.load_from(bytes.data(), bytes.size());
    Status st = use(ar);
    if (!st.ok()) return Status(st.code(), path + ": " + st.message());
  } catch (const c10::Error& e) {
    return DataLossError(path + ": cannot load: " + e.what_without_backtrace());
  } catch (const std::exception& e) {
    return DataLossError(path + ": cannot load: " + e.what());
  }
  return Status::Ok();
}

Status CheckModuleArchive(const torch::nn::Module& m, torch::serialize::InputArchive& ar,
                          const std::string& prefix) {
  for (const auto& p : m.named_parameters(/*recurse=*/false)) {
    RETURN_IF_ERROR(ReadTensorLike(ar, p.key(), p.value(), prefix + p.key(), "the model's").status());
  }
  for (const auto& b : m.named_buffers(/*recurse=*/false)) {
    RETURN_IF_ERROR(ReadTensorLike(ar, b.key(), b.value(), prefix + b.key(), "the model's").status());
  }
  for (const auto& c : m.named_children()) {
    torch::serialize::InputArchive sub;
    if (!ar.try_read(c.key(), sub)) return DataLossError("no module " + prefix + c.key());
    RETURN_IF_ERROR(CheckModuleArchive(*c.value(), sub, prefix + c.key() + "."));
  }
  return Status::Ok();
}

}  // namespace mixture::learner
