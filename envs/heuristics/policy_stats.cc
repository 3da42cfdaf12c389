#include "envs/heuristics/policy_stats.h"

#include <algorithm>
#include <cmath>

#include "envs/env.h"
#include "envs/fire_commander.h"
#include "envs/heuristics/heuristic.h"

namespace mixture::envs {

StatusOr<ReferencePolicy> ParseReferencePolicy(const std::string& name) {
  if (name == "random") return ReferencePolicy::kRandom;
  if (name == "stay") return ReferencePolicy::kStay;
  if (name == "heuristic") return ReferencePolicy::kHeuristic;
  return InvalidArgumentError("--policy: unknown policy '" + name + "' (random|stay|heuristic)");
}

LengthStats Summarize(std::vector<double> values) {
  LengthStats s;
  if (values.empty()) return s;
  const double n = static_cast<double>(values.size());
  double sum = 0.0;
  for (double v : values) sum += v;
  s.mean = sum / n;
  double sq = 0.0;
  for (double v : values) sq += (v - s.mean) * (v - s.mean);
  s.std = std::sqrt(sq / n);
  std::sort(values.begin(), values.end());
  const size_t mid = values.size() / 2;
  s.median = values.size() % 2 ? values[mid] : 0.5 * (values[mid - 1] + values[mid]);
  s.max = values.back();
  return s;
}

EpisodeStats RunReferencePolicy(std::shared_ptr<const core::EnvSpec> spec, ReferencePolicy policy,
                                int episodes, uint64_t seed, void (*progress)(int, int)) {
  auto env = MakeEnv(spec);
  std::unique_ptr<Heuristic> heuristic;
  if (policy == ReferencePolicy::kHeuristic) heuristic = MakeHeuristic(spec);
  const auto* fire = dynamic_cast<const FireEnvBase*>(env.get());
  const int n = spec->num_agents();
  std::vector<float> obs(spec->total_obs_size), rewards(n);
  std::vector<int32_t> actions(n, kStay);
  EpisodeStats stats;
  std::vector<double> burning_sum(kBurningCheckpoints.size(), 0.0);
  int wins = 0;
  for (int k = 0; k < episodes; ++k) {
    const uint64_t episode_seed = Rng::DeriveSeed(seed, k);
    env->Reset(episode_seed);
    Rng rng(Rng::DeriveSeed(episode_seed, 1));
    if (heuristic) heuristic->Reset(Rng::DeriveSeed(episode_seed, 2));
    StepResult r;
    size_t checkpoint = 0;
    while (!r.done) {
      if (policy == ReferencePolicy::kRandom) {
        for (int i = 0; i < n; ++i) actions[i] = static_cast<int32_t>(rng.UniformInt(spec->num_actions(i)));
      } else if (heuristic) {
        env->Observe(obs.data());
        heuristic->Act(obs.data(), actions.data());
      }
      r = env->Step(actions.data(), rewards.data());
      while (fire && checkpoint < kBurningCheckpoints.size() &&
             env->t() == kBurningCheckpoints[checkpoint]) {
        burning_sum[checkpoint++] += fire->num_burning();
      }
    }
    for (; fire && checkpoint < kBurningCheckpoints.size(); ++checkpoint) {
      burning_sum[checkpoint] += fire->num_burning();
    }
    stats.lengths.push_back(env->t());
    wins += r.won;
    if (progress && (k + 1) % 100 == 0) progress(k + 1, episodes);
  }
  stats.won_fraction = episodes > 0 ? static_cast<double>(wins) / episodes : 0.0;
  if (fire) {
    for (double s : burning_sum) stats.burning_cells.push_back(s / std::max(1, episodes));
  }
  return stats;
}

}  // namespace mixture::envs
