// The BLAS thread count the learner uses when the user gives none (the pools themselves are
// set by model::SetComputeThreads).
#pragma once

#include "core/trainer_config.h"
#include "model/compute_threads.h"

namespace mixture::learner {

// 1 when the fused update splits its minibatches over threads of its own (update_threads > 1)
// or the model is small (hidden < 128), else every core.
int DefaultBlasThreads(const core::TrainerConfig& config);

}  // namespace mixture::learner
