#include "learner/threads.h"

#include <dlfcn.h>

#include <torch/torch.h>

namespace mixture::learner {

void SetComputeThreads(int threads) {
  torch::set_num_threads(threads);
  // OpenBLAS reads OPENBLAS_NUM_THREADS when it loads, before main; its setter is looked up at
  // run time so that the build does not depend on which BLAS provides libblas.so.3.
  using SetThreads = void (*)(int);
  if (auto fn = reinterpret_cast<SetThreads>(dlsym(RTLD_DEFAULT, "openblas_set_num_threads"))) {
    fn(threads);
  }
}

}  // namespace mixture::learner
