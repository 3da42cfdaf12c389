#include "learner/losses.h"

#include "common/logging.h"
#include "model/layers.h"
#include "learner/returns.h"

namespace mixture::learner {

torch::Tensor NormalizeAdvantages(const torch::Tensor& advantages, const torch::Tensor& mask) {
  torch::NoGradGuard no_grad;
  const torch::Tensor mean = model::MaskedMean(advantages, mask);
  const torch::Tensor var = model::MaskedMean((advantages - mean).pow(2), mask);
  return (advantages - mean) / (var.sqrt() + 1e-8);
}

torch::Tensor PpoPolicyLoss(const torch::Tensor& log_probs, const torch::Tensor& old_log_probs,
                            const torch::Tensor& advantages, const torch::Tensor& mask,
                            double clip) {
  const torch::Tensor a = NormalizeAdvantages(advantages, mask);
  const torch::Tensor ratio = torch::exp(log_probs - old_log_probs.detach());
  const torch::Tensor surrogate =
      torch::min(ratio * a, torch::clamp(ratio, 1.0 - clip, 1.0 + clip) * a);
  return -model::MaskedMean(surrogate, mask).sum();
}

torch::Tensor ValueLoss(const torch::Tensor& values, const torch::Tensor& targets,
                        const torch::Tensor& mask) {
  return model::MaskedMean((values - targets.detach()).pow(2), mask).sum();
}

torch::Tensor BcLoss(const torch::Tensor& log_probs, const torch::Tensor& mask) {
  return -model::MaskedMean(log_probs, mask).sum();
}

torch::Tensor DiscriminatorLoss(const torch::Tensor& policy_logits,
                                const torch::Tensor& expert_logits) {
  // -log(1 - sigmoid(l)) = softplus(l); -log(sigmoid(l)) = softplus(-l).
  return torch::softplus(policy_logits).mean() + torch::softplus(-expert_logits).mean();
}

std::pair<torch::Tensor, torch::Tensor> ComputeGae(const torch::Tensor& rewards,
                                                   const torch::Tensor& values,
                                                   const torch::Tensor& terminals, double gamma,
                                                   double lambda) {
  MIXTURE_CHECK(rewards.dim() == 3 && rewards.sizes() == values.sizes());
  MIXTURE_CHECK(terminals.dim() == 2 && terminals.size(0) == rewards.size(0) &&
                terminals.size(1) == rewards.size(1));
  const torch::Tensor r = rewards.detach().to(torch::kCPU, torch::kFloat).contiguous();
  const torch::Tensor v = values.detach().to(torch::kCPU, torch::kFloat).contiguous();
  const torch::Tensor d = terminals.to(torch::kCPU, torch::kUInt8).contiguous();
  torch::Tensor advantages = torch::empty_like(r);
  torch::Tensor targets = torch::empty_like(r);
  ComputeGae(r.data_ptr<float>(), v.data_ptr<float>(), d.data_ptr<uint8_t>(), r.size(0),
             static_cast<int>(r.size(1)), static_cast<int>(r.size(2)), gamma, lambda,
             advantages.data_ptr<float>(), targets.data_ptr<float>());
  return {advantages, targets};
}

}  // namespace mixture::learner
