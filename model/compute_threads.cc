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

ScopedBlasThreads::ScopedBlasThreads(int blas_threads) {
  const int now = openblas_get_num_threads();
  if (blas_threads <= 0 || blas_threads == now) return;
  previous_ = now;
  openblas_set_num_threads(blas_threads);
}

ScopedBlasThreads::~ScopedBlasThreads() {
  if (previous_ > 0) openblas_set_num_threads(previous_);
}

}  // namespace mixture::model
