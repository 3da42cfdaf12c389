// FusedSampler: a policy's rollout step (TeamPolicy::Sample) as hand-written passes over the
// LibTorch module's weights (model/fused_layers.h), without LibTorch operators.
#pragma once

#include <cstdint>
#include <memory>

#include "core/model_config.h"

namespace mixture::model {
class TeamPolicy;
}  // namespace mixture::model

namespace mixture::actor {

// TeamPolicy::Sample without LibTorch operators: one step of encoder, GRU, communication
// (fully connected or attention) and heads for B team observations, then one categorical draw
// per agent (and per message) by inverse CDF from 64-bit draws of the policy's generator. Head
// permutations are drawn from the policy's permuter exactly as its Forward does. Used by
// Sampler (actor/sampler.h) when ModelConfig::fused_sampling is set.
class FusedSampler {
 public:
  static bool Supports(const core::ModelConfig& model);
  explicit FusedSampler(model::TeamPolicy& policy);
  ~FusedSampler();
  FusedSampler(const FusedSampler&) = delete;
  FusedSampler& operator=(const FusedSampler&) = delete;

  // obs [B, F], hidden [B, N, H] -> actions / messages [B, N] int64 (messages only with
  // comm, else not written), log_probs [B, N] (message + action), next hidden [B, N, H], all
  // buffers owned by the caller. `draw(draw_state)` returns 64 random bits.
  void Sample(int64_t batch, const float* obs, const float* hidden, uint64_t (*draw)(void*),
              void* draw_state, int64_t* actions, int64_t* messages, float* log_probs,
              float* next_hidden);

 private:
  struct State;
  std::unique_ptr<State> s_;
};

}  // namespace mixture::actor
