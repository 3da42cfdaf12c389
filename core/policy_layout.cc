#include "core/policy_layout.h"

#include <string>

#include "core/team_layout.h"

namespace mixture::core {
namespace {

class Builder {
 public:
  std::vector<TensorLayout> tensors;

  void Linear(const std::string& name, int64_t in, int64_t out) {
    Add(name + ".weight", {out, in});
    Add(name + ".bias", {out});
  }
  void Gru(const std::string& name, int64_t h) {
    Add(name + ".weight_ih_l0", {3 * h, h});
    Add(name + ".weight_hh_l0", {3 * h, h});
    Add(name + ".bias_ih_l0", {3 * h});
    Add(name + ".bias_hh_l0", {3 * h});
  }
  // model::MultiHeadAttention: packed input projection, then the output projection.
  void Attention(const std::string& name, int64_t h) {
    Add(name + ".in_proj_weight", {3 * h, h});
    Add(name + ".in_proj_bias", {3 * h});
    Linear(name + ".out_proj", h, h);
  }
  void LayerNorm(const std::string& name, int64_t h) {
    Add(name + ".weight", {h});
    Add(name + ".bias", {h});
  }
  // model::Mlp: fc0, fc1, ... between consecutive sizes.
  void Mlp(const std::string& name, const std::vector<int64_t>& sizes) {
    for (size_t k = 0; k + 1 < sizes.size(); ++k) {
      Linear(name + ".fc" + std::to_string(k), sizes[k], sizes[k + 1]);
    }
  }

 private:
  void Add(const std::string& name, std::vector<int64_t> shape) {
    tensors.push_back({"p:" + name, std::move(shape)});  // the policy has no buffers
  }
};

void ReverseModel(const TeamLayout& layout, const ModelConfig& model, Builder* b) {
  const int64_t h = model.hidden;
  if (model.mim == MimKind::kMlp) {
    const int64_t in = layout.team_logits() + static_cast<int64_t>(layout.num_agents() - 1) * h;
    for (int c = 0; c < layout.num_classes(); ++c) {
      b->Mlp("mim." + layout.cls(c).name + "_reverse", {in, h, h, h});
    }
  } else if (model.mim == MimKind::kAttention) {
    for (int c = 0; c < layout.num_classes(); ++c) {
      const ClassLayout& cl = layout.cls(c);
      b->Linear("mim." + cl.name + "_reverse_embed", cl.num_logits + h, h);
      b->Linear("mim." + cl.name + "_reverse_query", cl.num_logits, h);
      b->Attention("mim." + cl.name + "_reverse_attention", h);
    }
    b->Linear("mim.reverse_projection", h, h);
  }
}

}  // namespace

std::vector<TensorLayout> PolicyTensors(const EnvSpec& spec, const ModelConfig& model) {
  const TeamLayout layout(spec, model.comm_size);
  const int64_t h = model.hidden;
  const int64_t head_in = model.comm == CommKind::kFullyConnected ? layout.num_agents() * h : h;
  Builder b;
  for (int c = 0; c < layout.num_classes(); ++c) {
    const ClassLayout& cl = layout.cls(c);
    b.Linear(cl.name + "_encoder", cl.obs_size, h);
    b.Gru(cl.name + "_gru", h);
    b.Linear(cl.name + "_head", head_in, cl.num_logits);
  }
  if (model.comm == CommKind::kAttention) {
    b.Attention("comm_attention", h);  // the heads split it without parameters of their own
    if (model.comm_layer_norm) b.LayerNorm("comm_norm", h);
  }
  ReverseModel(layout, model, &b);
  return std::move(b.tensors);
}

PolicyLayoutInfo PolicyLayout(const EnvSpec& spec, const ModelConfig& model) {
  const std::vector<TensorLayout> tensors = PolicyTensors(spec, model);
  PolicyLayoutInfo info;
  info.layout_hash = LayoutHash(tensors);
  for (const TensorLayout& t : tensors) info.num_values += t.numel();
  return info;
}

}  // namespace mixture::core
