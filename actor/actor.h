// The actor role: E env copies stepped with the newest policy (actor::RolloutWorker), each
// env's whole episodes published as one Trajectory chunk tagged with the policy version. It
// starts once the first PolicyWeights arrive (transient-local: a late joiner gets the latest
// at once), picks up newer weights between collections, publishes at most steps_per_version
// team steps per policy version (source-side backpressure: it waits for the learner), and stops on Control STOP or SIGINT/SIGTERM.
#pragma once

#include <cstdint>
#include <string>

#include "common/dds/runtime.h"
#include "common/status.h"
#include "core/trainer_config.h"

namespace mixture::actor {

struct ActorOptions {
  dds::RunAddress run;
  core::TrainerConfig config;
  int actor_id = 0;
  int num_envs = 8;
  int64_t collect_steps = 512;   // team steps per collection (over all envs)
  double metrics_period = 1.0;   // seconds
  int64_t max_chunks = 0;        // stop after publishing this many chunks (0 = no limit)
  // Team steps published per policy version before waiting for newer weights (the actor's
  // share of one iteration's data plus slack; 0 = config.rollout_steps).
  int64_t steps_per_version = 0;
};

Status RunActor(const ActorOptions& options);

// The eval role: evaluates the newest weights every `config.eval_every` versions (and the
// final one) on config.eval_episodes episodes (x `repeats`: the §8.4 protocol), publishes the result as Metrics, keeps
// `dir/best/` (strictly better evaluations, written atomically) and `dir/evals.csv`.
struct EvalServiceOptions {
  dds::RunAddress run;
  core::TrainerConfig config;
  std::string dir;
  int eval_id = 0;
  // 1: one evaluation of eval_episodes (the §8.2 checkpoint selection, as in process);
  // R > 1: the §8.4 protocol, R repeats of eval_episodes, selecting on their mean.
  int repeats = 1;
};

Status RunEvalService(const EvalServiceOptions& options);

}  // namespace mixture::actor
