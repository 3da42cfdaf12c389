#include "model/compute_threads.h"

#include <cblas.h>

#include <torch/torch.h>

namespace mixture::model {

void SetComputeThreads(int threads, int blas_threads) {
  torch::set_num_threads(threads);
  // OpenBLAS reads OPENBLAS_NUM_THREADS when it loads, before main; this sets it afterwards.
  openblas_set_num_threads(blas_threads);
}

void SetComputeThreads(int threads) { SetComputeThreads(threads, threads); }

}  // namespace mixture::model
