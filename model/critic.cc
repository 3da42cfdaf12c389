#include "model/critic.h"

namespace mixture::model {

Critic::Critic(const core::EnvSpec& spec, const core::ModelConfig& config, uint64_t seed)
    : layout_(spec, config.comm_size), permuter_(layout_, config.permute_within_classes, seed) {
  const int64_t h = config.hidden;
  for (int c = 0; c < layout_.num_classes(); ++c) {
    const core::ClassLayout& cl = layout_.cls(c);
    const int64_t in = layout_.team_obs_size() + layout_.team_logits() - cl.num_logits;
    mlps_.push_back(register_module(cl.name + "_critic", Mlp(std::vector<int64_t>{in, h, h, 1})));
    ShrinkWeight(mlps_.back()->last(), 0.01);
  }
}

torch::Tensor Critic::Forward(const torch::Tensor& obs, const torch::Tensor& actions,
                              const torch::Tensor& messages) {
  const int64_t f = layout_.team_obs_size();
  const torch::Tensor x = torch::cat({obs, TeamOneHot(layout_, actions, messages)}, -1);
  std::vector<torch::Tensor> values;
  for (int c = 0; c < layout_.num_classes(); ++c) {
    const core::ClassLayout& cl = layout_.cls(c);
    std::vector<int64_t> index;
    for (int i = cl.first_agent; i < cl.first_agent + cl.count; ++i) {
      for (int j : permuter_.DrawOthers(i)) {
        AppendRange(index, layout_.obs_offset(j), layout_.obs_size(j));
        AppendRange(index, f + layout_.logit_offset(j), layout_.num_logits(j));
      }
      AppendRange(index, layout_.obs_offset(i), layout_.obs_size(i));
    }
    values.push_back(mlps_[c]->forward(GatherFeatures(x, index, cl.count)).squeeze(-1));
  }
  return values.size() == 1 ? values[0] : torch::cat(values, -1);
}

}  // namespace mixture::model
