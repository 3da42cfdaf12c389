#include "learner/state_files.h"

#include <algorithm>
#include <cstring>
#include <map>
#include <sstream>

#include "common/file_util.h"
#include "learner/archive_check.h"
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

// Where LibTorch's zip reader put each read of the file (first byte of the buffer -> bytes):
// a stored record is read in one piece into the buffer that becomes its tensors' storage.
using ReadSizes = std::map<const void*, size_t>;

// The elements `t` spans in its storage (offset + the last element's index + 1), or -1 when a
// stride or the offset is negative or the sum overflows; 0 for an empty tensor.
int64_t StorageExtent(const torch::Tensor& t) {
  if (t.numel() == 0) return 0;
  int64_t last = t.storage_offset();
  if (last < 0) return -1;
  for (int64_t d = 0; d < t.dim(); ++d) {
    int64_t step = 0;
    if (t.stride(d) < 0 || __builtin_mul_overflow(t.size(d) - 1, t.stride(d), &step) ||
        __builtin_add_overflow(last, step, &last)) {
      return -1;
    }
  }
  return last + 1;
}

// `t` lies within its storage and its storage within the bytes the file holds for it.
Status CheckTensor(const torch::Tensor& t, const std::string& name, const ReadSizes& reads) {
  if (!t.defined() || t.numel() == 0) return Status::Ok();
  if (t.layout() != torch::kStrided || !t.device().is_cpu() || !t.has_storage()) {
    return DataLossError("tensor " + name + " is no dense CPU tensor");
  }
  const size_t nbytes = t.storage().nbytes();
  const auto read = reads.find(t.storage().data());
  if (read == reads.end() || read->second < nbytes) {
    return DataLossError("tensor " + name + " claims a storage of " + std::to_string(nbytes) +
                         " bytes, the file holds " +
                         (read == reads.end() ? std::string("no record") : std::to_string(read->second) + " bytes") +
                         " for it");
  }
  const int64_t extent = StorageExtent(t);
  const int64_t capacity = static_cast<int64_t>(nbytes / t.element_size());
  if (extent < 0 || extent > capacity) {
    return DataLossError("tensor " + name + " (" + ShapeText(t) + ", storage offset " +
                         std::to_string(t.storage_offset()) + ") reaches past its storage of " +
                         std::to_string(capacity) + " elements");
  }
  return Status::Ok();
}

// Every tensor attribute of `ar` and of its submodules (nested at most 32 deep) is within the
// bytes the file holds: LibTorch 1.13's unpickler takes a storage's size, a tensor's sizes,
// strides and storage offset as the archive states them, so a crafted file can describe a
// tensor larger than the bytes behind it, and reading it (our readers, Module::load's tensors in
// the training passes, item()) would read past them.
Status CheckTensorsInFile(torch::serialize::InputArchive& ar, const ReadSizes& reads,
                          const std::string& prefix = "", int depth = 0) {
  if (depth > 32) return DataLossError("modules nested deeper than 32 at " + prefix);
  for (const std::string& key : ar.keys()) {
    c10::IValue value;
    if (!ar.try_read(key, value)) continue;
    if (value.isTensor()) {
      RETURN_IF_ERROR(CheckTensor(value.toTensor(), prefix + key, reads));
    } else if (value.isObject()) {
      torch::serialize::InputArchive sub;
      if (ar.try_read(key, sub)) RETURN_IF_ERROR(CheckTensorsInFile(sub, reads, prefix + key + ".", depth + 1));
    }
  }
  return Status::Ok();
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

StatusOr<std::string> SerializeArchive(const std::string& path, const ArchiveFill& fill) {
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
  return bytes;
}

Status WriteArchive(const std::string& dir, const std::string& name, const ArchiveFill& fill,
                    std::vector<StateFile>* files) {
  const std::string path = dir + "/" + name;
  ASSIGN_OR_RETURN(const std::string bytes, SerializeArchive(path, fill));
  Status written = WriteFileAtomically(path, bytes);
  if (!written.ok())
    return Status(written.code(), "cannot write " + path + ": " + written.message());
  if (files != nullptr)
    files->push_back(StateFile{name, bytes.size(), Crc32(bytes.data(), bytes.size())});
  return Status::Ok();
}

Status ReadArchive(const std::string& dir, const std::string& name,
                   const std::vector<StateFile>* expected, const ArchiveFill& like,
                   const std::function<Status(torch::serialize::InputArchive&)>& use) {
  const std::string path = dir + "/" + name;
  ASSIGN_OR_RETURN(const std::string bytes, ReadChecked(path, name, expected));
  return ParseArchive(path, bytes, like, use);
}

Status ParseArchive(const std::string& path, const std::string& bytes, const ArchiveFill& like,
                    const std::function<Status(torch::serialize::InputArchive&)>& use) {
  // Some LibTorch errors carry no text (the TorchScript parser's, on a damaged code/ entry).
  auto cannot_load = [&path](const std::string& why) {
    return DataLossError(path + ": cannot load: " + (why.empty() ? "LibTorch gave no reason" : why));
  };
  try {
    ASSIGN_OR_RETURN(const std::string ours, SerializeArchive(path, like));
    Status st = CheckArchiveLikeOurs(bytes, ours);
    if (st.code() == StatusCode::kInternal) return Status(st.code(), path + ": " + st.message());
    if (!st.ok()) return cannot_load(st.message());
    ReadSizes reads;
    const auto read = [&bytes, &reads](uint64_t pos, void* buf, size_t n) -> size_t {
      if (pos >= bytes.size()) return 0;
      n = std::min<size_t>(n, bytes.size() - pos);
      std::memcpy(buf, bytes.data() + pos, n);
      reads[buf] = n;
      return n;
    };
    torch::serialize::InputArchive ar;
    ar.load_from(read, [&bytes] { return bytes.size(); });
    st = CheckTensorsInFile(ar, reads);
    if (!st.ok()) return cannot_load(st.message());
    st = use(ar);
    if (!st.ok()) return Status(st.code(), path + ": " + st.message());
  } catch (const c10::Error& e) {
    return cannot_load(e.what_without_backtrace());
  } catch (const std::exception& e) {
    return cannot_load(e.what());
  } catch (...) {
    return cannot_load("an exception of unknown type");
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
