// Discriminator: the per-class GAIL discriminators of §6.1, Linear(in -> W) - ReLU - Linear(W, W)
// - ReLU - Linear(W -> 1) (default init), shared by the class's agents. Returns logits (D =
// sigmoid(logit)); rewards are log D = log_sigmoid(logit). kLocal: [o_i, onehot(a_i)];
// kMixed: [all observations in a within-class-permuted sorted order (one permutation per call,
// shared by every agent and row), onehot(a_i)]. Not thread-safe (draws permutations).
#pragma once

#include <cstdint>
#include <vector>

#include "core/env_spec.h"
#include "model/layers.h"
#include "core/model_config.h"
#include "core/team_layout.h"

namespace mixture::model {

class Discriminator : public torch::nn::Module {
 public:
  // config.discriminator must not be kNone (checked).
  Discriminator(const core::EnvSpec& spec, const core::ModelConfig& config, uint64_t seed = 0);
  // Copies would share submodules; use FlattenModule / UnflattenModule to copy weights.
  Discriminator(const Discriminator&) = delete;
  Discriminator& operator=(const Discriminator&) = delete;

  // obs [..., F], actions / messages [..., N] int64 (messages undefined without comm)
  // -> logits [..., N] (env order).
  torch::Tensor Logits(const torch::Tensor& obs, const torch::Tensor& actions,
                       const torch::Tensor& messages = {});
  // GAIL rewards log D [..., N], without gradient.
  torch::Tensor Rewards(const torch::Tensor& obs, const torch::Tensor& actions,
                        const torch::Tensor& messages = {});

  core::DiscriminatorKind kind() const { return kind_; }
  const core::TeamLayout& layout() const { return layout_; }
  void Seed(uint64_t seed) { permuter_.Seed(seed); }
  Mlp& mlp(int c) { return mlps_[c]; }
  core::WithinClassPermuter& permuter() { return permuter_; }

 private:
  // Class c's mixed inputs [..., n_c, F + A_c] from [obs | team one-hot] [..., F + sum A].
  torch::Tensor MixedInputs(const torch::Tensor& obs_and_actions, int c,
                            const std::vector<int>& order) const;

  core::DiscriminatorKind kind_;
  core::TeamLayout layout_;
  core::WithinClassPermuter permuter_;
  std::vector<Mlp> mlps_;  // per class
};

}  // namespace mixture::model
