// RolloutWorker: steps a VectorEnv with the current policy (no gradients) and cuts each env's
// whole episodes into a TrajectoryChunk with segment starts, stored hidden states and behaviour
// log-probs. Transport-agnostic: the in-process trainer and the distributed actor both use it.
// Owns its envs and its policy copy; not thread-safe.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "common/status.h"
#include "core/env_spec.h"
#include "core/flat_weights.h"
#include "core/model_config.h"
#include "core/trajectory.h"

namespace mixture::actor {

class RolloutWorker {
 public:
  RolloutWorker(std::shared_ptr<const core::EnvSpec> spec, const core::ModelConfig& model,
                int num_envs, int segment_length, uint64_t seed);
  ~RolloutWorker();
  RolloutWorker(const RolloutWorker&) = delete;
  RolloutWorker& operator=(const RolloutWorker&) = delete;

  // Installs new policy weights; fails (keeping the old ones) on a layout mismatch.
  Status SetWeights(const core::FlatWeights& weights, int64_t version);
  int64_t policy_version() const { return version_; }

  // Steps every env until it has at least ceil(min_team_steps / E) steps and its current
  // episode ended; returns one chunk per env (env order). Envs are at an episode start before
  // and after the call. Reseeds the policy's sampling from (seed, call index).
  std::vector<core::TrajectoryChunk> Collect(int64_t min_team_steps);

  // Where the envs and the sampling streams stand, for checkpoints (valid between Collects).
  struct State {
    uint64_t calls = 0;
    std::vector<uint64_t> current_episodes;
  };
  State state() const;
  Status Restore(const State& state);

  // Episode statistics of the calls so far.
  int64_t env_steps() const { return env_steps_; }
  int num_envs() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int64_t version_ = 0;
  int64_t env_steps_ = 0;
};

}  // namespace mixture::actor
