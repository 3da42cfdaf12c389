#include "model/layers.h"

#include "common/logging.h"

namespace mixture::model {
namespace {

// `x`'s sizes with the last dimension replaced by `tail`.
std::vector<int64_t> WithTail(const torch::Tensor& x, std::initializer_list<int64_t> tail) {
  std::vector<int64_t> sizes = x.sizes().vec();
  sizes.pop_back();
  sizes.insert(sizes.end(), tail);
  return sizes;
}

}  // namespace

MultiHeadAttentionImpl::MultiHeadAttentionImpl(int64_t embed_dim, int64_t num_heads)
    : embed_dim_(embed_dim), num_heads_(num_heads), head_dim_(embed_dim / num_heads) {
  MIXTURE_CHECK(num_heads > 0 && embed_dim % num_heads == 0);
  in_proj_weight = register_parameter("in_proj_weight", torch::empty({3 * embed_dim, embed_dim}));
  in_proj_bias = register_parameter("in_proj_bias", torch::zeros({3 * embed_dim}));
  out_proj = register_module("out_proj", torch::nn::Linear(embed_dim, embed_dim));
  torch::NoGradGuard no_grad;
  torch::nn::init::xavier_uniform_(in_proj_weight);
  out_proj->bias.zero_();
}

torch::Tensor MultiHeadAttentionImpl::forward(const torch::Tensor& x) {
  const std::vector<torch::Tensor> qkv =
      torch::linear(x, in_proj_weight, in_proj_bias).chunk(3, /*dim=*/-1);
  const torch::Tensor q = SplitHeads(qkv[0] * scale());
  const torch::Tensor scores = torch::matmul(q, SplitHeads(qkv[1]).transpose(-2, -1));
  const torch::Tensor mixed = torch::matmul(torch::softmax(scores, -1), SplitHeads(qkv[2]));
  return out_proj->forward(MergeHeads(mixed));
}

torch::Tensor MultiHeadAttentionImpl::Project(const torch::Tensor& x, int part) const {
  return torch::linear(x, in_proj_weight.narrow(0, part * embed_dim_, embed_dim_),
                       in_proj_bias.narrow(0, part * embed_dim_, embed_dim_));
}

torch::Tensor MultiHeadAttentionImpl::SplitHeads(const torch::Tensor& x) const {
  return x.reshape(WithTail(x, {num_heads_, head_dim_})).transpose(-3, -2);
}

torch::Tensor MultiHeadAttentionImpl::MergeHeads(const torch::Tensor& x) const {
  const torch::Tensor t = x.transpose(-3, -2);  // [..., L, heads, d]
  std::vector<int64_t> sizes = t.sizes().vec();
  sizes.resize(sizes.size() - 2);
  sizes.push_back(embed_dim_);
  return t.reshape(sizes);
}

MlpImpl::MlpImpl(const std::vector<int64_t>& sizes) {
  MIXTURE_CHECK(sizes.size() >= 2);
  for (size_t k = 0; k + 1 < sizes.size(); ++k) {
    layers_.push_back(
        register_module("fc" + std::to_string(k), torch::nn::Linear(sizes[k], sizes[k + 1])));
  }
}

torch::Tensor MlpImpl::forward(torch::Tensor x) {
  for (size_t k = 0; k < layers_.size(); ++k) {
    x = layers_[k]->forward(x);
    if (k + 1 < layers_.size()) x = torch::relu(x);
  }
  return x;
}

void ShrinkWeight(torch::nn::Linear& layer, double factor) {
  torch::NoGradGuard no_grad;
  layer->weight.mul_(factor);
}

torch::Tensor TeamOneHot(const core::TeamLayout& layout, const torch::Tensor& actions,
                         const torch::Tensor& messages) {
  MIXTURE_CHECK(actions.size(-1) == layout.num_agents());
  MIXTURE_CHECK(messages.defined() == (layout.comm_size() > 0));
  std::vector<torch::Tensor> blocks;
  for (int c = 0; c < layout.num_classes(); ++c) {
    const core::ClassLayout& cl = layout.cls(c);
    torch::Tensor one_hot =
        torch::one_hot(actions.narrow(-1, cl.first_agent, cl.count), cl.num_actions);
    if (layout.comm_size() > 0) {
      const torch::Tensor m = messages.narrow(-1, cl.first_agent, cl.count);
      one_hot = torch::cat({torch::one_hot(m, layout.comm_size()), one_hot}, -1);
    }
    blocks.push_back(one_hot.to(torch::kFloat));
  }
  return FlattenClasses(blocks);
}

void AppendRange(std::vector<int64_t>& index, int64_t offset, int64_t size) {
  for (int64_t k = 0; k < size; ++k) index.push_back(offset + k);
}

torch::Tensor GatherFeatures(const torch::Tensor& x, const std::vector<int64_t>& index,
                             int64_t targets) {
  const int64_t total = static_cast<int64_t>(index.size());
  MIXTURE_CHECK(targets > 0 && total % targets == 0);
  const torch::Tensor idx = torch::tensor(index, torch::dtype(torch::kLong)).to(x.device());
  return x.index_select(-1, idx).reshape(WithTail(x, {targets, total / targets}));
}

torch::Tensor FlattenClasses(const std::vector<torch::Tensor>& blocks) {
  std::vector<torch::Tensor> flat;
  flat.reserve(blocks.size());
  for (const torch::Tensor& b : blocks) flat.push_back(b.flatten(-2));
  return flat.size() == 1 ? flat[0] : torch::cat(flat, -1);
}

torch::Tensor ClassSlice(const torch::Tensor& x, int64_t offset, int64_t count, int64_t size) {
  return x.narrow(-1, offset, count * size).reshape(WithTail(x, {count, size}));
}

torch::Tensor ClassObservation(const core::TeamLayout& layout, const torch::Tensor& obs, int c) {
  const core::ClassLayout& cl = layout.cls(c);
  MIXTURE_CHECK(obs.size(-1) == layout.team_obs_size());
  return ClassSlice(obs, cl.obs_offset, cl.count, cl.obs_size);
}

torch::Tensor MaskedMean(const torch::Tensor& x, const torch::Tensor& mask) {
  std::vector<int64_t> dims(x.dim() - 1);
  for (int64_t d = 0; d < x.dim() - 1; ++d) dims[d] = d;
  if (!mask.defined()) return x.mean(dims);
  MIXTURE_CHECK(mask.dim() == x.dim() - 1);
  const torch::Tensor m = mask.to(x.dtype()).unsqueeze(-1);
  return (x * m).sum(dims) / m.sum().clamp_min(1.0);
}

}  // namespace mixture::model
