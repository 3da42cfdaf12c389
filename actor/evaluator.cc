#include "model/module_weights.h"
#include "actor/evaluator.h"

#include <cmath>
#include <cstring>

#include <torch/torch.h>

#include "common/rng.h"
#include "envs/vector_env.h"
#include "actor/sampler.h"
#include "model/team_policy.h"

namespace mixture::actor {

struct Evaluator::Impl {
  Impl(std::shared_ptr<const core::EnvSpec> s, const core::ModelConfig& model)
      : spec(std::move(s)), policy(*spec, model, 0) {
    policy.eval();
  }
  std::shared_ptr<const core::EnvSpec> spec;
  model::TeamPolicy policy;
  Sampler sampler{policy};
};

Evaluator::Evaluator(std::shared_ptr<const core::EnvSpec> spec, const core::ModelConfig& model)
    : impl_(std::make_unique<Impl>(std::move(spec), model)) {}
Evaluator::~Evaluator() = default;

Status Evaluator::SetWeights(const core::FlatWeights& weights) {
  return model::UnflattenModule(weights, impl_->policy);
}

EvalResult Evaluator::Run(int episodes, uint64_t seed) {
  torch::NoGradGuard no_grad;
  model::TeamPolicy& policy = impl_->policy;
  policy.Seed(Rng::DeriveSeed(seed, 1));
  const int k = policy.config().comm_size;
  envs::VectorEnv venv(impl_->spec, episodes, seed, k);
  const int n = venv.num_agents(), f = venv.team_obs_size();
  std::vector<uint8_t> active(episodes, 1);
  std::vector<int32_t> actions(static_cast<size_t>(episodes) * n), messages;
  if (k > 0) messages.resize(actions.size());
  EvalResult result;
  result.lengths.assign(episodes, 0.0);
  torch::Tensor hidden = policy.InitialHidden(episodes);
  int remaining = episodes, wins = 0;
  while (remaining > 0) {
    torch::Tensor obs = torch::from_blob(const_cast<float*>(venv.observations()), {episodes, f});
    model::SampledActions s = impl_->sampler.Sample(obs, hidden);
    torch::Tensor a = s.actions.to(torch::kInt32).contiguous();
    std::memcpy(actions.data(), a.data_ptr<int32_t>(), sizeof(int32_t) * actions.size());
    if (k > 0) {
      torch::Tensor m = s.messages.to(torch::kInt32).contiguous();
      std::memcpy(messages.data(), m.data_ptr<int32_t>(), sizeof(int32_t) * messages.size());
    }
    venv.Step(actions.data(), k > 0 ? messages.data() : nullptr, active.data());
    hidden = s.hidden;
    for (int e = 0; e < episodes; ++e) {
      if (!active[e] || !venv.dones()[e]) continue;
      active[e] = 0;
      --remaining;
      result.lengths[e] = venv.episode_lengths()[e];
      wins += venv.wons()[e];
    }
  }
  double sum = 0;
  for (double l : result.lengths) sum += l;
  result.mean_length = sum / episodes;
  result.win_rate = static_cast<double>(wins) / episodes;
  return result;
}

ProtocolResult Evaluator::RunProtocol(int episodes, int repeats, uint64_t seed) {
  ProtocolResult p;
  double wins = 0;
  for (int r = 0; r < repeats; ++r) {
    const EvalResult e = Run(episodes, Rng::DeriveSeed(seed, r));
    p.repeat_means.push_back(e.mean_length);
    wins += e.win_rate;
  }
  for (double m : p.repeat_means) p.steps_to_win_mean += m / repeats;
  for (double m : p.repeat_means) {
    p.steps_to_win_std += (m - p.steps_to_win_mean) * (m - p.steps_to_win_mean) / repeats;
  }
  p.steps_to_win_std = std::sqrt(p.steps_to_win_std);
  p.win_rate = wins / repeats;
  return p;
}

}  // namespace mixture::actor
