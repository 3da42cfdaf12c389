// MIM reverse models (§5.6): predict each agent's own GRU embedding z_i from the action logits
// (and embeddings) of the same training forward pass. Per-class parts are shared by the class.
// Owned by TeamPolicy; not thread-safe (the MLP model draws permutations).
#pragma once

#include <cstdint>
#include <vector>

#include "model/layers.h"
#include "core/team_layout.h"

namespace mixture::model {

class ReverseModel : public torch::nn::Module {
 public:
  // logits [T, B, n_c, A_c] and z [T, B, n_c, H] per class -> predicted z per class
  // [T, B, n_c, H]. Leading dimensions may be any; they are shared by all blocks.
  virtual std::vector<torch::Tensor> Predict(const std::vector<torch::Tensor>& logits,
                                             const std::vector<torch::Tensor>& z) = 0;
};

// RecurrentMIMAgents2 (easy MixTURE): per class Linear(sum_j A_j + (N-1)H -> H) - ReLU -
// Linear(H, H) - ReLU - Linear(H, H) over [logits_j, z_j] of the other agents in a fresh
// within-class-permuted sorted order (one draw per target agent and call), then logits_i.
class MlpReverseModel : public ReverseModel {
 public:
  MlpReverseModel(const core::TeamLayout& layout, int hidden, bool permute, uint64_t seed);
  std::vector<torch::Tensor> Predict(const std::vector<torch::Tensor>& logits,
                                     const std::vector<torch::Tensor>& z) override;
  void Seed(uint64_t seed) { permuter_.Seed(seed); }
  Mlp& mlp(int c) { return mlps_[c]; }
  core::WithinClassPermuter& permuter() { return permuter_; }

 private:
  core::TeamLayout layout_;
  int hidden_;
  core::WithinClassPermuter permuter_;
  std::vector<Mlp> mlps_;  // per class
};

// FullAttentionMIMAgents (medium/hard MixTURE): per class E_c = Linear(A_c + H -> H),
// D_c = Linear(A_c -> H), reverse attention RA_c (`heads` heads, the reference's 2); one shared
// P = Linear(H -> H).
// Agent i: tokens ReLU(E(logits_j, z_j)) for every agent j (with or without i itself, see
// `include_self`, QUIRK Q4) plus ReLU(D(logits_i)) last; RA over them; output at the last
// token; z_hat_i = P(ReLU(.)). Predict computes the N shared tokens and their keys / values
// once per (t, b) and class, and only the last token's query per target agent; it equals the
// naive per-agent evaluation built from the public pieces below.
class AttentionReverseModel : public ReverseModel {
 public:
  AttentionReverseModel(const core::TeamLayout& layout, int hidden, int heads, bool include_self);
  std::vector<torch::Tensor> Predict(const std::vector<torch::Tensor>& logits,
                                     const std::vector<torch::Tensor>& z) override;

  // Shared tokens ReLU(E_c([logits_j, z_j])) of all agents, env order: [..., N, H].
  torch::Tensor SharedTokens(const std::vector<torch::Tensor>& logits,
                             const std::vector<torch::Tensor>& z);
  // Last tokens ReLU(D_c(logits_i)) of class c's agents: [..., n_c, H].
  torch::Tensor QueryTokens(const torch::Tensor& class_logits, int c);
  MultiHeadAttention& attention(int c) { return attentions_[c]; }
  torch::nn::Linear& embed(int c) { return embed_[c]; }
  torch::nn::Linear& decode(int c) { return decode_[c]; }
  torch::nn::Linear& projection() { return projection_; }
  // P(ReLU(attention output)).
  torch::Tensor Output(const torch::Tensor& x) { return projection_->forward(torch::relu(x)); }
  bool include_self() const { return include_self_; }

 private:
  // Last-token attention output of RA_c for class c's agents: [..., n_c, H].
  torch::Tensor AttendLast(const torch::Tensor& shared, const torch::Tensor& query, int c);

  core::TeamLayout layout_;
  bool include_self_;
  std::vector<torch::nn::Linear> embed_;        // E_c
  std::vector<torch::nn::Linear> decode_;       // D_c
  std::vector<MultiHeadAttention> attentions_;  // RA_c
  torch::nn::Linear projection_{nullptr};       // P
};

}  // namespace mixture::model
