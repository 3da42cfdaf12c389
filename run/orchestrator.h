// `mixture train` over DDS: prepares the run directory (the one resume path,
// learner/run_start.h), starts replay, learner, actors and eval as child processes of this
// binary (run/children.h owns them), prints progress from the learner's and eval's metrics,
// reports a child whose process exists but that sends no Metrics (run/stall_watch.h: "replay
// has sent nothing for 10 s (process N is stopped)"; replay and actors after 10 s, eval 120 s),
// restarts a child killed by a signal (a crash, the OOM killer, kill -9: at most max_restarts
// times per child within 10 min, back-off doubling from 1 s; the learner from RUN/state, the
// replay with RUN/expert.demo when it exists; "train: replay died (signal 9), restarted (1/5)"),
// stops the run with the cause when a child exits with a status or the bound is spent,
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
  int64_t max_policy_lag = 0;  // 0: on-policy (docs/benchmarks.md "Main job")
  int eval_repeats = 1;        // the eval role's repeats per evaluation
  // Restarts of one child killed by a signal within 10 min (run/restart_policy.h); 0: a dead
  // child stops the run.
  int max_restarts = 5;
  // A child silent this long while its DDS lease has expired is killed and restarted (a
  // restart as any other); run/supervisor.h gives every role's limits.
  double silence_seconds = 10;
  bool prepare_only = false;   // write config.pbtxt, demos and run_id, start nothing
  std::string run_id;          // empty: derived from the run directory's name
  std::string secure_dir;      // empty: no DDS Security
};

// Upper bound of --actors (each is a child process).
inline constexpr int kMaxActors = 256;

// Every option is checked before anything is written or started; errors name the flag.
// Bounds: --actors [0, 256], --envs-per-actor [0, 4096] (num_envs' bound), --max-policy-lag
// [0, 10^6], --eval-repeats [1, 1000], --domain [-1, 232], --max-restarts [0, 1000], --silence-seconds [1, 3600]. A
// config's demo_file is read and checked against the preset (envs::ReadDemoFile) before the run
// directory is written, with or without --prepare.
Status CheckDistributedOptions(const DistributedOptions& d);

Status RunDistributed(const TrainOptions& options, const DistributedOptions& d);

}  // namespace mixture::run
