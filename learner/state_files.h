// The files of a learner checkpoint (learner_state.cc only; it includes LibTorch): each LibTorch
// archive is serialised in memory and written with WriteFileAtomically, so a failed write (a
// full disk) is a Status naming the file and the cause, never an exception inside LibTorch's
// file writer (whose destructor would terminate the process). Reading takes the file whole,
// checks it against the manifest's size and CRC-32, and parses it from memory; every LibTorch
// error becomes a Status naming the file. Not thread-safe (stateless functions).
#pragma once

#include <torch/torch.h>

#include <functional>
#include <string>
#include <vector>

#include "common/status.h"
#include "learner/learner.h"

namespace mixture::learner {

// Writes the archive of one state file (Module::save, Adam::Save, the learner's state).
using ArchiveFill = std::function<void(torch::serialize::OutputArchive&)>;

// The bytes of the archive `fill` writes; InternalError naming `path` when LibTorch throws.
StatusOr<std::string> SerializeArchive(const std::string& path, const ArchiveFill& fill);

// Serialises the archive `fill` writes into dir/name; appends the file's size and CRC-32 to
// *files (when not null).
Status WriteArchive(const std::string& dir, const std::string& name, const ArchiveFill& fill,
                    std::vector<StateFile>* files);

// Reads dir/name (checked against `expected` when that lists files: a missing entry, another
// size or CRC-32 is DataLoss naming the file) and hands the parsed archive to `use`; `like`
// writes the archive this program would write for the file (the writer applied to the objects
// the file is read into), see ParseArchive. An error of `use` or a LibTorch exception comes back
// prefixed with the file's path.
Status ReadArchive(const std::string& dir, const std::string& name,
                   const std::vector<StateFile>* expected, const ArchiveFill& like,
                   const std::function<Status(torch::serialize::InputArchive&)>& use);

// ReadArchive's second half, for bytes already checked (tests/fuzz/state_file_fuzz.cc calls it
// with unchecked ones): parses `bytes` as a LibTorch archive and hands it to `use`. Before
// LibTorch parses anything, DataLoss for an archive
//  * whose records other than the value records (data.pkl, data/<n>) are not byte for byte those
//    of the archive `like` writes, or that lacks one of them, or repeats a name (in any case):
//    the TorchScript source (code/) that LibTorch compiles on load, its debug pickles and the
//    version records are then this build's own, never the file's (LibTorch 1.13's TorchScript
//    parser crashes on crafted source, tests/fuzz/findings-libtorch/);
//  * whose data.pkl (the pickled attributes and tensor headers, which LibTorch's unpickler reads)
//    is not the pickle of `like` but for its numbers: the same opcodes, strings, memo indices and
//    classes, only integers and floats (a tensor's sizes, strides, offset, element count) may
//    differ (a crafted memo index made the unpickler allocate 32 GB);
//  * with a compressed storage record or data.pkl (LibTorch writes none);
// and, after the parse, before `use`, for a tensor, of the archive or of its submodules, that
// reaches past the bytes the file holds for it (LibTorch 1.13 takes storage sizes, tensor sizes,
// strides and offsets from data.pkl unchecked). An error of `use` or any exception (LibTorch's,
// std::bad_alloc, anything thrown) comes back as a Status prefixed with `path`. What stays
// outside bytes for LibTorch: data.pkl's numbers and the storages' raw values.
Status ParseArchive(const std::string& path, const std::string& bytes, const ArchiveFill& like,
                    const std::function<Status(torch::serialize::InputArchive&)>& use);

// Whether `ar` holds every parameter and buffer of `m` (recursively) with m's shape and dtype.
// Module::load would take any shape (it replaces the tensors), and the fused passes read the
// tensors raw, so this runs before it.
Status CheckModuleArchive(const torch::nn::Module& m, torch::serialize::InputArchive& ar,
                          const std::string& prefix = "");

// "[2, 3] Float": a tensor's shape and dtype for error messages.
std::string ShapeText(const torch::Tensor& t);

// Archive key `key` as a tensor of want's shape and dtype; DataLoss "no tensor <name>" or
// "<name> is <shape>, <whose> is <shape>" otherwise (`whose`: "the model's", "the parameter's").
StatusOr<torch::Tensor> ReadTensorLike(torch::serialize::InputArchive& ar, const std::string& key,
                                       const torch::Tensor& want, const std::string& name,
                                       const char* whose);

// Archive key `key` as one int64 >= 0 (a counter); DataLoss naming the key otherwise.
StatusOr<int64_t> ReadCount(torch::serialize::InputArchive& ar, const std::string& key);

// `t` as a C++ vector when it holds `dtype` (DataLoss naming `key` otherwise).
template <typename T>
StatusOr<std::vector<T>> TensorValues(const torch::Tensor& t, torch::Dtype dtype, const char* key) {
  if (!t.defined() || t.scalar_type() != dtype) {
    return DataLossError(std::string("tensor ") + key + " has another type");
  }
  const torch::Tensor c = t.contiguous();
  return std::vector<T>(c.data_ptr<T>(), c.data_ptr<T>() + c.numel());
}

}  // namespace mixture::learner
