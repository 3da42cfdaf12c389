// Fuzzes the read of a checkpoint's state files (RUN/state/*.pt) past the manifest's size and
// CRC-32 check, the case of a crafted file whose CRC-32 the manifest matches: the bytes go
// straight to learner::ParseArchive (the comparison of every record but data.pkl and data/<n>
// with the archive the learner writes for the file, then ReadArchive's LibTorch read,
// InputArchive::load_from, with every exception turned into a Status) and the archive to what
// the learner does with it:
// CheckModuleArchive then Module::load for policy / critic / discriminator, Adam::Load for their
// optimisers, and for state.pt the reads learner_state.cc's LoadState makes (each key with its
// dtype; learner_state.cc itself needs the whole learner and is not linked). The first byte picks
// the file, the rest is its bytes (LibTorch 1.13's zip reader checks no entry CRC-32: a mutated
// entry reaches its parser as it is; code/ entries are TorchScript source, compiled on load).
// Models: state_file_models.h. LibTorch is prebuilt and uninstrumented: the coverage is ours
// only. With MIXTURE_FUZZ_VERBOSE set, each input's outcome is printed (to replay inputs).
#include <torch/torch.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "learner/state_files.h"
#include "tests/fuzz/state_file_models.h"

namespace {

using mixture::Status;
using mixture::fuzz::StateFileModels;
using torch::serialize::InputArchive;

Status LoadModule(torch::nn::Module& m, InputArchive& ar) {  // learner_state.cc's LoadModule
  RETURN_IF_ERROR(mixture::learner::CheckModuleArchive(m, ar));
  m.load(ar);
  for (const auto& p : m.named_parameters()) {
    if (!p.value().defined()) __builtin_trap();  // CheckModuleArchive let a hole through
  }
  return Status::Ok();
}

template <typename T>
Status Values(InputArchive& ar, const char* key, torch::Dtype dtype) {
  torch::Tensor t;
  ar.read(key, t);  // throws when missing, as learner_state.cc's Read
  return mixture::learner::TensorValues<T>(t, dtype, key).status();
}

// LoadState's reads of state.pt, in its order (its checks against the learner's demonstrations
// and samplers are not reproduced).
Status LoadState(InputArchive& ar) {
  using mixture::learner::ReadCount;
  RETURN_IF_ERROR(Values<double>(ar, "norm_acc", torch::kFloat64));
  RETURN_IF_ERROR(Values<int64_t>(ar, "norm_count", torch::kInt64));
  RETURN_IF_ERROR(Values<double>(ar, "norm_mean", torch::kFloat64));
  RETURN_IF_ERROR(Values<double>(ar, "norm_m2", torch::kFloat64));
  RETURN_IF_ERROR(Values<int64_t>(ar, "demo_order", torch::kInt64));
  torch::Tensor episodes;
  if (ar.try_read("demo_episodes", episodes)) (void)episodes.item<int64_t>();
  for (const char* key : {"demo_ptr", "iteration", "version"}) {
    RETURN_IF_ERROR(ReadCount(ar, key).status());
  }
  RETURN_IF_ERROR(Values<int32_t>(ar, "bc_cursor", torch::kInt32));
  RETURN_IF_ERROR(Values<float>(ar, "bc_hidden", torch::kFloat32));
  return ReadCount(ar, "bc_epochs").status();
}

Status Use(StateFileModels& m, int file, InputArchive& ar) {
  switch (file) {
    case 0: return LoadModule(m.policy, ar);
    case 1: return LoadModule(m.critic, ar);
    case 2: return LoadModule(m.discriminator, ar);
    case 3: return m.policy_opt.Load(ar);
    case 4: return m.critic_opt.Load(ar);
    case 5: return m.discriminator_opt.Load(ar);
    default: return LoadState(ar);
  }
}

StateFileModels& Models() {
  static StateFileModels* models = [] {
    torch::set_num_threads(1);
    return mixture::fuzz::MakeStateFileModels().release();  // lives for the process
  }();
  return *models;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* bytes, size_t size) {
  if (size < 1) return 0;
  const int file = bytes[0] % mixture::fuzz::kNumStateFiles;
  const std::string data(reinterpret_cast<const char*>(bytes) + 1, size - 1);
  const std::string path = std::string("RUN/state/") + mixture::fuzz::kStateFileNames[file];
  StateFileModels& m = Models();
  const Status st =
      mixture::learner::ParseArchive(path, data,
                                     [&](torch::serialize::OutputArchive& ar) { mixture::fuzz::WriteStateFile(m, file, ar); },
                                     [&](InputArchive& ar) { return Use(m, file, ar); });
  if (!st.ok() && st.message().rfind(path + ": ", 0) != 0) __builtin_trap();  // must name the file
  static const bool verbose = std::getenv("MIXTURE_FUZZ_VERBOSE") != nullptr;  // replaying inputs
  if (verbose) {
    std::fprintf(stderr, "%s\n", st.ok() ? (path + ": loaded").c_str() : st.message().c_str());
  }
  return 0;
}
