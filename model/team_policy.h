// TeamPolicy: the decentralised policies of one agent team (§5.3-§5.6). Per class: encoder
// ReLU(Linear(obs_c -> H)), GRU(H, H) and action head (weight x 0.01), shared by the class's
// agents; each agent has its own hidden state. Optional same-step differentiable communication
// (fully connected or attention) and MIM reverse model. Agents of a class are batched together.
//
// Tensor conventions (env order of agents everywhere, N agents, F = team observation size,
// see TeamLayout): obs [T, B, F] (a VectorEnv row per (t, b)), hidden [B, N, H], actions and
// messages [..., N] int64, per-agent results [..., N]. Per-class blocks are [T, B, n_c, ...].
// Parameter initialisation draws from LibTorch's global generator (torch::manual_seed);
// permutations and sampling use the module's own seeded generators. Not thread-safe.
#pragma once

#include <ATen/CPUGeneratorImpl.h>

#include <cstdint>
#include <memory>
#include <vector>

#include "core/env_spec.h"
#include "model/layers.h"
#include "core/model_config.h"
#include "model/reverse_models.h"
#include "core/team_layout.h"

namespace mixture::model {


struct PolicyOutput {
  std::vector<torch::Tensor> logits;      // per class [T, B, n_c, A_c] (comm logits first)
  std::vector<torch::Tensor> embeddings;  // per class [T, B, n_c, H]: GRU outputs z
  torch::Tensor hidden;                   // [B, N, H] GRU state after the last step
};

struct SampledActions {
  torch::Tensor actions;    // [B, N] int64 env actions
  torch::Tensor messages;   // [B, N] int64 messages, undefined when comm_size == 0
  torch::Tensor log_probs;  // [B, N] behaviour log-probabilities (message + action)
  torch::Tensor hidden;     // [B, N, H] next hidden state
};

class TeamPolicy : public torch::nn::Module {
 public:
  // `config` must pass ValidateModelConfig (checked).
  TeamPolicy(const core::EnvSpec& spec, const core::ModelConfig& config, uint64_t seed = 0);
  ~TeamPolicy() override;
  // Copies would share submodules; use FlattenModule / UnflattenModule to copy weights.
  TeamPolicy(const TeamPolicy&) = delete;
  TeamPolicy& operator=(const TeamPolicy&) = delete;

  // Runs T steps from `hidden` (gradients do not flow into it from the caller's side unless
  // it requires grad). Padded steps after a sequence's end do not affect earlier outputs.
  PolicyOutput Forward(const torch::Tensor& obs, const torch::Tensor& hidden);

  // One rollout step without gradient through LibTorch operators: obs [B, F], hidden
  // [B, N, H]. Always samples (§5.1). Rollouts and evaluation go through actor::Sampler, which
  // takes the hand-written FusedSampler when config().fused_sampling allows it (the same
  // distribution, drawn by inverse CDF instead of torch::multinomial, from generator()).
  SampledActions Sample(const torch::Tensor& obs, const torch::Tensor& hidden);
  // The seeded generator every draw of this policy takes its random bits from.
  at::Generator& generator() { return generator_; }

  // log pi(message) + log pi(action) per agent: logits as in PolicyOutput (leading dims L),
  // actions / messages [L..., N] -> [L..., N].
  torch::Tensor LogProb(const std::vector<torch::Tensor>& logits, const torch::Tensor& actions,
                        const torch::Tensor& messages) const;

  // lambda_mim * sum_i MSE(z_hat_i, z_i) over the valid steps of `mask` [T, B] (undefined = all)
  // and H; the target z is not detached (QUIRK Q5) unless config().mim_detach_target. A zero
  // scalar when the config has no MIM model.
  torch::Tensor MimLoss(const PolicyOutput& out, const torch::Tensor& mask = {});

  torch::Tensor InitialHidden(int64_t batch) const;  // zeros [B, N, H]

  // Parameter groups (§5.8): encoders, GRUs and heads; communication attention + LayerNorm;
  // reverse model. Their union is parameters().
  std::vector<torch::Tensor> core_parameters() const;
  std::vector<torch::Tensor> comm_parameters() const;
  std::vector<torch::Tensor> reverse_parameters() const;

  const core::TeamLayout& layout() const { return layout_; }
  const core::ModelConfig& config() const { return config_; }
  AttentionReverseModel* attention_reverse_model() const;  // nullptr unless mim = kAttention
  MlpReverseModel* mlp_reverse_model() const;              // nullptr unless mim = kMlp
  // Class c's modules and the permuter of the fully-connected head inputs, for the fused
  // update (learner/fused_ppo.h), which must draw the same permutations in the same order.
  torch::nn::Linear& encoder(int c) { return nets_[c].encoder; }
  torch::nn::GRU& gru(int c) { return nets_[c].gru; }
  torch::nn::Linear& head(int c) { return nets_[c].head; }
  core::WithinClassPermuter& head_permuter() { return permuter_; }
  MultiHeadAttention& comm_attention() { return attention_; }  // null unless comm = kAttention
  torch::nn::LayerNorm& comm_norm() { return norm_; }  // null unless comm_layer_norm too
  // Reseeds the permutation and sampling generators.
  void Seed(uint64_t seed);

 private:
  struct ClassNet {
    torch::nn::Linear encoder{nullptr};
    torch::nn::GRU gru{nullptr};
    torch::nn::Linear head{nullptr};
  };

  // Encoder + GRU of class c: obs [T, B, n, obs_c], h0 [B, n, H] -> (z [T, B, n, H], hT).
  std::pair<torch::Tensor, torch::Tensor> Recur(int c, const torch::Tensor& obs,
                                                const torch::Tensor& h0);
  std::vector<torch::Tensor> Heads(const std::vector<torch::Tensor>& z);
  // Class c's fully-connected head inputs [T, B, n_c, N * H] (§5.4).
  torch::Tensor FullyConnectedInputs(const torch::Tensor& z_flat, int c);
  // Samples one index per row of logits [..., K] -> [...].
  torch::Tensor SampleCategorical(const torch::Tensor& logits);

  core::ModelConfig config_;
  core::TeamLayout layout_;
  int hidden_;
  core::WithinClassPermuter permuter_;
  at::Generator generator_;
  std::vector<ClassNet> nets_;
  MultiHeadAttention attention_{nullptr};
  torch::nn::LayerNorm norm_{nullptr};
  std::shared_ptr<ReverseModel> reverse_;
};

}  // namespace mixture::model
