// Critic: the centralised per-class value functions (§5.7), shared by the class's agents.
// V_i = MLP_c([o_j, onehot(a_j)] for the other agents j in a fresh within-class-permuted
// sorted order, then o_i), MLP = Linear(in -> H) - ReLU - Linear(H, H) - ReLU - Linear(H -> 1)
// with the last weight x 0.01. Not thread-safe (draws permutations).
#pragma once

#include <cstdint>
#include <vector>

#include "core/env_spec.h"
#include "model/layers.h"
#include "core/model_config.h"
#include "core/team_layout.h"

namespace mixture::model {

class Critic : public torch::nn::Module {
 public:
  Critic(const core::EnvSpec& spec, const core::ModelConfig& config, uint64_t seed = 0);
  // Copies would share submodules; use FlattenModule / UnflattenModule to copy weights.
  Critic(const Critic&) = delete;
  Critic& operator=(const Critic&) = delete;

  // obs [..., F], actions / messages [..., N] int64 (messages undefined without comm)
  // -> values [..., N], env order. One permutation per target agent and call.
  torch::Tensor Forward(const torch::Tensor& obs, const torch::Tensor& actions,
                        const torch::Tensor& messages = {});

  const core::TeamLayout& layout() const { return layout_; }
  void Seed(uint64_t seed) { permuter_.Seed(seed); }
  Mlp& mlp(int c) { return mlps_[c]; }
  core::WithinClassPermuter& permuter() { return permuter_; }

 private:
  core::TeamLayout layout_;
  core::WithinClassPermuter permuter_;
  std::vector<Mlp> mlps_;  // per class
};

}  // namespace mixture::model
