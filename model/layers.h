// Building blocks shared by the learner's models: PyTorch-compatible multi-head self-attention,
// a ReLU MLP, team one-hot actions and the feature gather used for every per-agent
// concatenation. Includes <torch/torch.h>: include only from learner model files.
#pragma once

#include <torch/torch.h>

#include <cmath>
#include <cstdint>
#include <vector>

#include "core/team_layout.h"

namespace mixture::model {

// nn.MultiheadAttention(E, heads, bias=True) used as self-attention, no dropout, no mask
// (§5.1). Parameters carry PyTorch's names: in_proj_weight [3E, E] (Xavier-uniform),
// in_proj_bias [3E] (0), out_proj.{weight, bias} (default Linear init, bias 0).
class MultiHeadAttentionImpl : public torch::nn::Module {
 public:
  MultiHeadAttentionImpl(int64_t embed_dim, int64_t num_heads);

  // Self-attention over tokens x [..., L, E] -> [..., L, E].
  torch::Tensor forward(const torch::Tensor& x);

  // Pieces for callers that attend with a subset of queries. `part` 0 = query, 1 = key,
  // 2 = value: x [..., E] -> [..., E].
  torch::Tensor Project(const torch::Tensor& x, int part) const;
  // [..., L, E] <-> [..., heads, L, E / heads].
  torch::Tensor SplitHeads(const torch::Tensor& x) const;
  torch::Tensor MergeHeads(const torch::Tensor& x) const;
  torch::Tensor OutProject(const torch::Tensor& x) { return out_proj->forward(x); }
  double scale() const { return 1.0 / std::sqrt(static_cast<double>(head_dim_)); }

  torch::Tensor in_proj_weight;
  torch::Tensor in_proj_bias;
  torch::nn::Linear out_proj{nullptr};

 private:
  int64_t embed_dim_;
  int64_t num_heads_;
  int64_t head_dim_;
};
TORCH_MODULE(MultiHeadAttention);

// Linear(sizes[0] -> sizes[1]) - ReLU - ... - Linear(-> sizes.back()), no activation at the
// end; layers are named fc0, fc1, ...
class MlpImpl : public torch::nn::Module {
 public:
  explicit MlpImpl(const std::vector<int64_t>& sizes);
  torch::Tensor forward(torch::Tensor x);
  torch::nn::Linear& last() { return layers_.back(); }
  const std::vector<torch::nn::Linear>& layers() const { return layers_; }

 private:
  std::vector<torch::nn::Linear> layers_;
};
TORCH_MODULE(Mlp);

// Multiplies a layer's weight (not its bias) by `factor` ("head shrink", §5.1).
void ShrinkWeight(torch::nn::Linear& layer, double factor);

// One-hot team actions [..., team_logits] (env order; per agent [message one-hot | action
// one-hot]) from actions [..., N] int64 and messages [..., N] int64 (undefined without comm).
torch::Tensor TeamOneHot(const core::TeamLayout& layout, const torch::Tensor& actions,
                         const torch::Tensor& messages);

// Appends offset, offset + 1, ..., offset + size - 1.
void AppendRange(std::vector<int64_t>& index, int64_t offset, int64_t size);

// x [..., F] and an index listing, target after target, the L features of each of `targets`
// rows -> [..., targets, L]. Used to build every per-agent concatenation in one gather.
torch::Tensor GatherFeatures(const torch::Tensor& x, const std::vector<int64_t>& index,
                             int64_t targets);

// Flattens per-class blocks [..., n_c, S_c] into [..., sum n_c S_c] (class-major, env order).
torch::Tensor FlattenClasses(const std::vector<torch::Tensor>& blocks);

// x [..., F] -> [..., count, size] holding x[..., offset : offset + count * size].
torch::Tensor ClassSlice(const torch::Tensor& x, int64_t offset, int64_t count, int64_t size);

// Per class, the block [..., n_c, obs_c] of a team observation [..., F].
torch::Tensor ClassObservation(const core::TeamLayout& layout, const torch::Tensor& obs, int c);

// Mean over every dimension but the last, counting only rows where `mask` (shape of x without
// its last dimension, float or bool; undefined = all rows) is set: x [..., N] -> [N].
torch::Tensor MaskedMean(const torch::Tensor& x, const torch::Tensor& mask);

}  // namespace mixture::model
