#include "model/reverse_models.h"

#include <limits>

#include "common/logging.h"

namespace mixture::model {

MlpReverseModel::MlpReverseModel(const core::TeamLayout& layout, int hidden, bool permute, uint64_t seed)
    : layout_(layout), hidden_(hidden), permuter_(layout, permute, seed) {
  const int n = layout.num_agents();
  const int64_t in = layout.team_logits() + static_cast<int64_t>(n - 1) * hidden;
  for (int c = 0; c < layout.num_classes(); ++c) {
    mlps_.push_back(register_module(layout.cls(c).name + "_reverse",
                                    Mlp(std::vector<int64_t>{in, hidden, hidden, hidden})));
  }
}

std::vector<torch::Tensor> MlpReverseModel::Predict(const std::vector<torch::Tensor>& logits,
                                                    const std::vector<torch::Tensor>& z) {
  // x = [all logits (env order) | all embeddings (env order)].
  const torch::Tensor x = torch::cat({FlattenClasses(logits), FlattenClasses(z)}, -1);
  const int64_t z_offset = layout_.team_logits();
  std::vector<torch::Tensor> out;
  for (int c = 0; c < layout_.num_classes(); ++c) {
    const core::ClassLayout& cl = layout_.cls(c);
    std::vector<int64_t> index;
    for (int i = cl.first_agent; i < cl.first_agent + cl.count; ++i) {
      for (int j : permuter_.DrawOthers(i)) {
        AppendRange(index, layout_.logit_offset(j), layout_.num_logits(j));
        AppendRange(index, z_offset + static_cast<int64_t>(j) * hidden_, hidden_);
      }
      AppendRange(index, layout_.logit_offset(i), layout_.num_logits(i));
    }
    out.push_back(mlps_[c]->forward(GatherFeatures(x, index, cl.count)));
  }
  return out;
}

AttentionReverseModel::AttentionReverseModel(const core::TeamLayout& layout, int hidden, int heads,
                                             bool include_self)
    : layout_(layout), include_self_(include_self) {
  for (int c = 0; c < layout.num_classes(); ++c) {
    const core::ClassLayout& cl = layout.cls(c);
    embed_.push_back(register_module(cl.name + "_reverse_embed",
                                     torch::nn::Linear(cl.num_logits + hidden, hidden)));
    decode_.push_back(
        register_module(cl.name + "_reverse_query", torch::nn::Linear(cl.num_logits, hidden)));
    attentions_.push_back(
        register_module(cl.name + "_reverse_attention", MultiHeadAttention(hidden, heads)));
  }
  projection_ = register_module("reverse_projection", torch::nn::Linear(hidden, hidden));
}

torch::Tensor AttentionReverseModel::SharedTokens(const std::vector<torch::Tensor>& logits,
                                                  const std::vector<torch::Tensor>& z) {
  std::vector<torch::Tensor> tokens;
  for (int c = 0; c < layout_.num_classes(); ++c) {
    tokens.push_back(torch::relu(embed_[c]->forward(torch::cat({logits[c], z[c]}, -1))));
  }
  return torch::cat(tokens, -2);
}

torch::Tensor AttentionReverseModel::QueryTokens(const torch::Tensor& class_logits, int c) {
  return torch::relu(decode_[c]->forward(class_logits));
}

torch::Tensor AttentionReverseModel::AttendLast(const torch::Tensor& shared,
                                                const torch::Tensor& query, int c) {
  MultiHeadAttention& ra = attentions_[c];
  const torch::Tensor keys = ra->SplitHeads(ra->Project(shared, 1));            // [..., h, N, d]
  const torch::Tensor values = ra->SplitHeads(ra->Project(shared, 2));          // [..., h, N, d]
  const torch::Tensor q = ra->SplitHeads(ra->Project(query, 0) * ra->scale());  // [..., h, n, d]
  const torch::Tensor own_k = ra->SplitHeads(ra->Project(query, 1));
  const torch::Tensor own_v = ra->SplitHeads(ra->Project(query, 2));
  torch::Tensor shared_scores = torch::matmul(q, keys.transpose(-2, -1));  // [..., h, n, N]
  if (!include_self_) {
    const core::ClassLayout& cl = layout_.cls(c);
    torch::Tensor self_mask = torch::zeros({cl.count, layout_.num_agents()}, torch::kBool);
    for (int k = 0; k < cl.count; ++k) self_mask[k][cl.first_agent + k] = true;
    shared_scores = shared_scores.masked_fill(self_mask.to(shared.device()),
                                              -std::numeric_limits<float>::infinity());
  }
  const torch::Tensor own_score = (q * own_k).sum(-1, /*keepdim=*/true);  // [..., h, n, 1]
  const torch::Tensor weights = torch::softmax(torch::cat({shared_scores, own_score}, -1), -1);
  const int64_t n = layout_.num_agents();
  const torch::Tensor mixed = torch::matmul(weights.narrow(-1, 0, n), values) +
                              weights.narrow(-1, n, 1) * own_v;  // [..., h, n, d]
  return ra->OutProject(ra->MergeHeads(mixed));
}

std::vector<torch::Tensor> AttentionReverseModel::Predict(const std::vector<torch::Tensor>& logits,
                                                          const std::vector<torch::Tensor>& z) {
  const torch::Tensor shared = SharedTokens(logits, z);
  std::vector<torch::Tensor> out;
  for (int c = 0; c < layout_.num_classes(); ++c) {
    out.push_back(Output(AttendLast(shared, QueryTokens(logits[c], c), c)));
  }
  return out;
}

}  // namespace mixture::model
