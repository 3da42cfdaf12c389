// The BLAS thread count the learner uses when the user gives none (the pools themselves are
// set by model::SetComputeThreads).
#pragma once

#include "core/trainer_config.h"
#include "model/compute_threads.h"

namespace mixture::learner {

// 1 when the fused update splits its minibatches over threads of its own (update_threads > 1)
// or the model is small (hidden < 128), else every core.
int DefaultBlasThreads(const core::TrainerConfig& config);

// The BLAS threads of the in-process rollout and evaluation (serial stretches where the fused
// update's threads sit idle): with no --blas-threads given (`blas_threads` 0) and a 256-wide
// fused model split over update threads, as many as the update uses (at most the cores);
// otherwise 0, the process's setting. Measured in docs/benchmarks.md ("rollout threads").
int RolloutBlasThreads(const core::TrainerConfig& config, int blas_threads);

}  // namespace mixture::learner
