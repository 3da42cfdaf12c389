#include "learner/threads.h"

#include <algorithm>
#include <thread>

#include "learner/fused_ppo.h"

namespace mixture::learner {

int DefaultBlasThreads(const core::TrainerConfig& config) {
  if (config.model.hidden < 128) return 1;
  if (FusedPpo::Supports(config) && config.update_threads > 1) return 1;
  return std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
}

int RolloutBlasThreads(const core::TrainerConfig& config, int blas_threads) {
  if (blas_threads > 0 || config.model.hidden < 128) return 0;
  if (!FusedPpo::Supports(config) || config.update_threads <= 1) return 0;
  return std::min(config.update_threads, std::max(1, static_cast<int>(std::thread::hardware_concurrency())));
}

}  // namespace mixture::learner
