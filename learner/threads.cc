#include "learner/threads.h"

#include <dlfcn.h>

#include <algorithm>
#include <thread>

#include <torch/torch.h>

#include "learner/fused_ppo.h"
#include "learner/trainer_config.h"

namespace mixture::learner {

void SetComputeThreads(int threads, int blas_threads) {
  torch::set_num_threads(threads);
  // OpenBLAS reads OPENBLAS_NUM_THREADS when it loads, before main; its setter is looked up at
  // run time so that the build does not depend on which BLAS provides libblas.so.3.
  using SetThreads = void (*)(int);
  if (auto fn = reinterpret_cast<SetThreads>(dlsym(RTLD_DEFAULT, "openblas_set_num_threads"))) {
    fn(blas_threads);
  }
}

void SetComputeThreads(int threads) { SetComputeThreads(threads, threads); }

int DefaultBlasThreads(const TrainerConfig& config) {
  if (config.model.hidden < 128) return 1;
  if (FusedPpo::Supports(config) && config.update_threads > 1) return 1;
  return std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
}

}  // namespace mixture::learner
