// `mixture train` over DDS: prepares the run directory (the one resume path,
// learner/run_start.h), starts replay, learner, actors and eval as child processes of this
// binary (run/children.h owns them), prints progress from the learner's and eval's metrics,
// stops every child when the learner is done and eval has scored its last weights, and runs the
// final §8.4 protocol on best/. With secure_dir (deploy/secure-run.sh) every process joins with
// its role's DDS Security identity (docs/security.md).
#pragma once

#include <cstdint>
#include <string>

#include "common/status.h"
#include "run/trainer.h"

namespace mixture::run {

struct DistributedOptions {
  int actors = 2;
  int envs_per_actor = 0;      // 0 = num_envs / actors
  int domain = -1;             // DDS domain (-1 = the configured default)
  int64_t max_policy_lag = 1;
  int eval_repeats = 1;        // the eval role's repeats per evaluation
  bool prepare_only = false;   // write config.pbtxt, demos and run_id, start nothing
  std::string run_id;          // empty: derived from the run directory's name
  std::string secure_dir;      // empty: no DDS Security
};

// Every option is checked before anything is written or started; errors name the flag.
Status CheckDistributedOptions(const DistributedOptions& d);

Status RunDistributed(const TrainOptions& options, const DistributedOptions& d);

}  // namespace mixture::run
