#include "model/discriminator.h"

#include "common/logging.h"

namespace mixture::model {

Discriminator::Discriminator(const core::EnvSpec& spec, const core::ModelConfig& config, uint64_t seed)
    : kind_(config.discriminator),
      layout_(spec, config.comm_size),
      permuter_(layout_, config.permute_within_classes, seed) {
  MIXTURE_CHECK(kind_ != core::DiscriminatorKind::kNone);
  const int64_t w = config.discriminator_width;
  for (int c = 0; c < layout_.num_classes(); ++c) {
    const core::ClassLayout& cl = layout_.cls(c);
    const int64_t obs_in =
        kind_ == core::DiscriminatorKind::kMixed ? layout_.team_obs_size() : cl.obs_size;
    mlps_.push_back(register_module(cl.name + "_discriminator",
                                    Mlp(std::vector<int64_t>{obs_in + cl.num_logits, w, w, 1})));
  }
}

torch::Tensor Discriminator::MixedInputs(const torch::Tensor& obs_and_actions, int c,
                                         const std::vector<int>& order) const {
  const core::ClassLayout& cl = layout_.cls(c);
  const int64_t f = layout_.team_obs_size();
  std::vector<int64_t> index;
  for (int i = cl.first_agent; i < cl.first_agent + cl.count; ++i) {
    for (int j : order) AppendRange(index, layout_.obs_offset(j), layout_.obs_size(j));
    AppendRange(index, f + layout_.logit_offset(i), cl.num_logits);
  }
  return GatherFeatures(obs_and_actions, index, cl.count);
}

torch::Tensor Discriminator::Logits(const torch::Tensor& obs, const torch::Tensor& actions,
                                    const torch::Tensor& messages) {
  const torch::Tensor one_hot = TeamOneHot(layout_, actions, messages);
  const bool mixed = kind_ == core::DiscriminatorKind::kMixed;
  const std::vector<int> order = mixed ? permuter_.Draw() : std::vector<int>();
  const torch::Tensor x = mixed ? torch::cat({obs, one_hot}, -1) : torch::Tensor();
  std::vector<torch::Tensor> logits;
  for (int c = 0; c < layout_.num_classes(); ++c) {
    const core::ClassLayout& cl = layout_.cls(c);
    torch::Tensor in;
    if (mixed) {
      in = MixedInputs(x, c, order);
    } else {
      in = torch::cat({ClassObservation(layout_, obs, c),
                       ClassSlice(one_hot, cl.logit_offset, cl.count, cl.num_logits)},
                      -1);
    }
    logits.push_back(mlps_[c]->forward(in).squeeze(-1));
  }
  return logits.size() == 1 ? logits[0] : torch::cat(logits, -1);
}

torch::Tensor Discriminator::Rewards(const torch::Tensor& obs, const torch::Tensor& actions,
                                     const torch::Tensor& messages) {
  torch::NoGradGuard no_grad;
  return torch::log_sigmoid(Logits(obs, actions, messages));
}

}  // namespace mixture::model
