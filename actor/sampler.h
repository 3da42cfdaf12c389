// Sampler: the rollout / evaluation step of a policy. With ModelConfig::fused_sampling (and a
// model FusedSampler supports) the step runs through the hand-written FusedSampler, else
// through TeamPolicy::Sample's LibTorch operators; both draw from the policy's generator.
#pragma once

#include <memory>

#include "model/team_policy.h"

namespace mixture::actor {

class FusedSampler;

class Sampler {
 public:
  // `policy` must outlive the sampler; weights loaded into it later are seen.
  explicit Sampler(model::TeamPolicy& policy);
  ~Sampler();
  Sampler(const Sampler&) = delete;
  Sampler& operator=(const Sampler&) = delete;

  // One step without gradient: obs [B, F], hidden [B, N, H].
  model::SampledActions Sample(const torch::Tensor& obs, const torch::Tensor& hidden);

 private:
  model::TeamPolicy& policy_;
  std::unique_ptr<FusedSampler> fused_;  // null: LibTorch path
};

}  // namespace mixture::actor
