// Learner: one training iteration of spec §7 on rollout chunks plus demonstrations —
// GAIL rewards with the current discriminator (or the environment reward for MARL), the
// running reward normaliser, one discriminator pass, then `epochs` PPO epochs over shuffled
// segments with value loss, MIM and (combined trainer) BC minibatches. Offline BC epochs serve
// BC+DC. Transport-agnostic: the in-process trainer and the distributed learner use it.
// Owns the models and optimisers; not thread-safe. The header keeps torch out (pimpl).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "common/status.h"
#include "envs/demos/demo_io.h"
#include "core/env_spec.h"
#include "core/flat_weights.h"
#include "core/trainer_config.h"
#include "core/trajectory.h"

namespace mixture::learner {

struct IterationMetrics {
  int64_t iteration = 0;
  int64_t env_steps = 0;        // team steps in this iteration's chunks
  int episodes = 0;             // episodes completed in the chunks
  double rollout_length = 0;    // mean length of those episodes
  double rollout_won = 0;
  double discriminator_loss = 0, expert_prob = 0, policy_prob = 0;
  double policy_loss = 0, value_loss = 0, bc_loss = 0, mim_loss = 0;
  double mean_reward = 0;       // mean normalised training reward
  int updates = 0;              // optimiser steps
  double seconds = 0;
  // Where the time went: rollout (set by the caller), rewards, discriminator, PPO epochs.
  double rollout_seconds = 0, reward_seconds = 0, discriminator_seconds = 0, ppo_seconds = 0;
  // Split of ppo_seconds: losses (forward, incl. BC), backward, optimiser (zero, clip, steps).
  double ppo_forward_seconds = 0, ppo_backward_seconds = 0, ppo_step_seconds = 0;
};

// One file of a saved training state as written: its name in the directory, size, CRC-32.
struct StateFile {
  std::string name;
  uint64_t size = 0;
  uint32_t crc32 = 0;
};

class Learner {
 public:
  // `demos` must match the spec (checked by the caller with ReadDemoFile(..., spec)); it may be
  // null only for methods that use no demonstrations (MARL at easy).
  static StatusOr<std::unique_ptr<Learner>> Create(const core::TrainerConfig& config,
                                                   std::shared_ptr<const core::EnvSpec> spec,
                                                   const envs::Demonstrations* demos);
  ~Learner();

  // One online iteration on `chunks` (whole episodes, any policy versions).
  IterationMetrics RunIteration(const std::vector<core::TrajectoryChunk>& chunks);
  // One offline BC epoch (BC+DC).
  IterationMetrics RunBcEpoch();

  // Appends demonstration episodes to the expert set (the live demonstrations of a running
  // training). From the next iteration the discriminator and BC see them: the new steps join
  // the discriminator's current pass over the expert steps (its unconsumed part is
  // reshuffled with them) and the new trajectories BC's current epoch; nothing already drawn
  // is repeated. Every episode is validated against the spec first (sizes, action and message
  // ranges); an error changes nothing. Fails for a learner created without demonstrations.
  Status AddDemonstrations(const std::vector<proto::DemoEpisode>& episodes);
  int64_t demo_episodes() const;
  int64_t demo_steps() const;

  core::FlatWeights PolicyWeights() const;
  // Every trainable tensor's current values, flattened, named "policy.<name>", "critic.<name>"
  // and "discriminator.<name>" (LibTorch parameter names, registration order). For tests and
  // diagnostics (which modules an update moved).
  std::vector<std::pair<std::string, std::vector<float>>> NamedParameterValues() const;
  // Greedy action accuracy of the current policy on the demonstrations: every demo episode is
  // replayed from zero hidden states (teacher-forced observations), and the fraction of
  // (step, agent) pairs whose argmax env-action logit equals the demonstrated action is
  // returned (messages are not scored). 0 without demonstrations. No gradients; the training
  // state is unchanged (permutation streams are reseeded at every iteration).
  double DemoActionAccuracy() const;
  int64_t version() const;     // increases by one per RunIteration / RunBcEpoch
  int64_t iteration() const;

  // Writes the full training state (models, optimisers, normaliser, BC and demo cursors,
  // counters) into `dir` (created; the caller makes it atomic). Load restores it; the
  // learner's demonstrations must be the checkpoint's or extend them (the checkpoint's
  // episodes first, in the same order, as after AddDemonstrations): the extra episodes then
  // join the restored samplers as AddDemonstrations would add them.
  // Save fails with a Status naming the file and the cause (a full disk: "No space left on
  // device"); *files (when not null) gets each written file's size and CRC-32, for the manifest.
  // Load checks each file against `expected` when that lists files (another size or CRC-32 is
  // DataLoss naming the file), then every tensor's type, shape and range; after an error the
  // learner is partly restored and must not be used.
  Status Save(const std::string& dir, std::vector<StateFile>* files = nullptr) const;
  Status Load(const std::string& dir, const std::vector<StateFile>* expected = nullptr);
  // Only the policy weights (for evaluation checkpoints).
  Status SavePolicy(const std::string& path) const;

 private:
  struct Impl;
  explicit Learner(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace mixture::learner
