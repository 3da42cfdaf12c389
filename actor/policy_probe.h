// PolicyProbe: a team policy stepped one team step at a time for viewing (`mixture watch`):
// the same TeamPolicy forward pass as training and evaluation (model/team_policy.h), with the
// sampled actions (always sampled, §5.1) and what the page shows of the communication — the
// attention weights (receiver x sender, mean over the heads, as nn.MultiheadAttention reports
// them) and each agent's outgoing message vector. This header does not include torch, so that
// ui/ can use it. Not thread-safe (its owner's lock guards it).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "common/status.h"
#include "core/env_spec.h"
#include "core/flat_weights.h"
#include "core/model_config.h"

namespace mixture::actor {

// One team step's decision. Agents in env order everywhere.
struct ProbeStep {
  std::vector<int32_t> actions;   // N env actions
  std::vector<int32_t> messages;  // N discrete messages (comm_size > 0), else empty
  // N x N attention weights, receiver x sender, rows summing to 1 (attention comm), else empty.
  std::vector<std::vector<float>> attention;
  // N rows: with differentiable comm (fully connected or attention) the GRU output z_i each
  // agent shares (H floats); with discrete comm only its message distribution (comm_size
  // probabilities); else empty.
  std::vector<std::vector<float>> message_vectors;
};

// A checkpoint directory (RUN/best, RUN/state, an eval role's best/): its resolved config, env
// spec and policy weights.
struct PolicyCheckpoint {
  std::string preset, method;
  core::ModelConfig model;
  std::shared_ptr<const core::EnvSpec> spec;
  core::FlatWeights weights;
  int64_t iteration = 0;
};
// Reads DIR/manifest.pbtxt and DIR/weights.bin; errors name the file.
StatusOr<PolicyCheckpoint> LoadPolicyCheckpoint(const std::string& dir);

class PolicyProbe {
 public:
  // `weights` must fit the model (InvalidArgument otherwise). `seed` seeds action sampling.
  static StatusOr<std::unique_ptr<PolicyProbe>> Create(std::shared_ptr<const core::EnvSpec> spec,
                                                       const core::ModelConfig& model,
                                                       const core::FlatWeights& weights, uint64_t seed);
  ~PolicyProbe();

  const core::ModelConfig& model() const;
  const core::EnvSpec& spec() const;
  // Floats of one team observation (VectorEnv row with the model's comm_size).
  int team_obs_size() const;

  // Replaces the weights (same layout); the hidden state is kept.
  Status SetWeights(const core::FlatWeights& weights);
  // Starts an episode: zero hidden state.
  void Reset();
  // One step from the team observation `obs` (team_obs_size() floats); advances the hidden state.
  ProbeStep Step(const float* obs);

 private:
  struct Impl;
  explicit PolicyProbe(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace mixture::actor
