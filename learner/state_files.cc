#include "learner/state_files.h"

#include <algorithm>
#include <cinttypes>
#include <cstdio>
#include <sstream>

#include "common/file_util.h"

namespace mixture::learner {
namespace {

std::string Hex(uint32_t v) {
  char buf[16];
  std::snprintf(buf, sizeof(buf), "%08" PRIx32, v);
  return buf;
}

std::string ShapeText(const torch::Tensor& t) {
  std::ostringstream out;
  out << t.sizes() << " " << t.scalar_type();
  return out.str();
}

bool SameKind(const torch::Tensor& a, const torch::Tensor& b) {
  return a.defined() && b.defined() && a.sizes().equals(b.sizes()) &&
         a.scalar_type() == b.scalar_type();
}

// The bytes of `path`, checked against its entry in `expected` (when that lists files).
StatusOr<std::string> ReadChecked(const std::string& path, const std::string& name,
                                  const std::vector<StateFile>* expected) {
  ASSIGN_OR_RETURN(std::string bytes, ReadFile(path));
  if (expected == nullptr || expected->empty()) return bytes;
  const auto it = std::find_if(expected->begin(), expected->end(),
                               [&](const StateFile& f) { return f.name == name; });
  if (it == expected->end()) {
    return DataLossError(path + ": not among the files the checkpoint's manifest records");
  }
  if (bytes.size() != it->size) {
    return DataLossError(path + ": " + std::to_string(bytes.size()) +
                         " bytes, the manifest records " + std::to_string(it->size) +
                         " (truncated or replaced)");
  }
  const uint32_t crc = Crc32(bytes.data(), bytes.size());
  if (crc != it->crc32) {
    return DataLossError(path + ": CRC-32 " + Hex(crc) + " differs from the manifest's " +
                         Hex(it->crc32) + " (the file is corrupt)");
  }
  return bytes;
}

Status CheckTensor(torch::serialize::InputArchive& ar, const std::string& key,
                   const torch::Tensor& want, const std::string& name) {
  torch::Tensor t;
  if (!ar.try_read(key, t)) return DataLossError("no tensor " + name);
  if (!SameKind(t, want)) {
    return DataLossError(name + " is " + ShapeText(t) + ", the model's is " + ShapeText(want));
  }
  return Status::Ok();
}

}  // namespace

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
    RETURN_IF_ERROR(CheckTensor(ar, p.key(), p.value(), prefix + p.key()));
  }
  for (const auto& b : m.named_buffers(/*recurse=*/false)) {
    RETURN_IF_ERROR(CheckTensor(ar, b.key(), b.value(), prefix + b.key()));
  }
  for (const auto& c : m.named_children()) {
    torch::serialize::InputArchive sub;
    if (!ar.try_read(c.key(), sub)) return DataLossError("no module " + prefix + c.key());
    RETURN_IF_ERROR(CheckModuleArchive(*c.value(), sub, prefix + c.key() + "."));
  }
  return Status::Ok();
}

}  // namespace mixture::learner
