// The learner role: asks the replay for the expert table at start and, at the start of every
// iteration, for the episodes added since (live demonstrations: Learner::AddDemonstrations,
// the whole set written to dir/expert.demo whenever it grew), then per iteration for
// config.rollout_steps team steps of the online table (policy versions within
// max_policy_lag), runs Learner::RunIteration (BC+DC: RunBcEpoch, no actors), publishes the new
// PolicyWeights (version = iteration count, monotonic across --resume) and its metrics, and
// checkpoints dir/state every `checkpoint_every` iterations (before publishing the weights),
// on Control STOP / SIGTERM and at the end (atomically: a kill -9 leaves the previous checkpoint intact).
#pragma once

#include <cstdint>
#include <string>

#include "common/dds/runtime.h"
#include "common/status.h"
#include "core/trainer_config.h"

namespace mixture::learner {

struct LearnerServiceOptions {
  dds::RunAddress run;
  core::TrainerConfig config;          // ignored with resume (read from dir/state)
  std::string dir;               // run directory (state/ lives here)
  bool resume = false;
  int checkpoint_every = 1;       // iterations between checkpoints (written before publishing)
  int64_t max_policy_lag = 0;  // 0: on-policy (docs/benchmarks.md "Main job")
  int learner_id = 0;
  int threads = 1, blas_threads = 0;
  int update_threads = 0;  // > 0: overrides the config's update_threads
  double request_timeout = 5.0;  // seconds before a request is repeated
};

Status RunLearnerService(const LearnerServiceOptions& options);

}  // namespace mixture::learner
