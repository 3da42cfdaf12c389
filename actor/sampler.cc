#include "actor/sampler.h"

#include <mutex>

#include "actor/fused_sampler.h"
#include "common/logging.h"

namespace mixture::actor {

Sampler::Sampler(model::TeamPolicy& policy) : policy_(policy) {
  if (FusedSampler::Supports(policy.config())) fused_ = std::make_unique<FusedSampler>(policy);
}

Sampler::~Sampler() = default;

model::SampledActions Sampler::Sample(const torch::Tensor& obs, const torch::Tensor& hidden) {
  if (!fused_) return policy_.Sample(obs, hidden);
  torch::NoGradGuard no_grad;
  const core::TeamLayout& layout = policy_.layout();
  const int64_t b = obs.size(0), n = layout.num_agents();
  MIXTURE_CHECK(obs.dim() == 2 && obs.size(1) == layout.team_obs_size() && hidden.dim() == 3 &&
                hidden.size(0) == b);
  const torch::Tensor o = obs.to(torch::kFloat).contiguous(), h = hidden.contiguous();
  model::SampledActions s;
  s.actions = torch::empty({b, n}, torch::kInt64);
  if (layout.comm_size() > 0) s.messages = torch::empty({b, n}, torch::kInt64);
  s.log_probs = torch::empty({b, n});
  s.hidden = torch::empty({b, n, static_cast<int64_t>(policy_.config().hidden)});
  auto* gen = at::check_generator<at::CPUGeneratorImpl>(policy_.generator());
  std::lock_guard<std::mutex> lock(gen->mutex_);
  fused_->Sample(
      b, o.data_ptr<float>(), h.data_ptr<float>(),
      [](void* g) -> uint64_t { return static_cast<at::CPUGeneratorImpl*>(g)->random64(); }, gen,
      s.actions.data_ptr<int64_t>(), s.messages.defined() ? s.messages.data_ptr<int64_t>() : nullptr,
      s.log_probs.data_ptr<float>(), s.hidden.data_ptr<float>());
  return s;
}

}  // namespace mixture::actor
