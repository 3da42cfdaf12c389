// The replay role: ingests Trajectory chunks (validated, into the online table under the
// rate limiter), Demonstration episodes (into the expert table, after the demo file loaded at
// start) and answers SampleRequests with SampleBatches. It reports actors whose writers went
// away (kill -9, crash) as lost sources, and publishes its table sizes, ingest rate, drops and
// rejections as Metrics.
#pragma once

#include <cstdint>
#include <string>

#include "common/dds/runtime.h"
#include "common/status.h"
#include "core/trainer_config.h"

namespace mixture::replay {

struct ReplayOptions {
  dds::RunAddress run;
  core::TrainerConfig config;
  std::string demo_file;              // expert table at start ("" = none)
  int64_t capacity_steps = 0;         // 0 = 4 x rollout_steps
  int64_t max_policy_lag = 0;  // 0: on-policy (docs/benchmarks.md "Main job")
  int64_t max_inserts_per_sample = 0; // 0 = 2 x rollout_steps
  double metrics_period = 1.0;
};

Status RunReplay(const ReplayOptions& options);

}  // namespace mixture::replay
