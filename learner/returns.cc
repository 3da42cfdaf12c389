#include "learner/returns.h"

#include <cmath>
#include <string>

namespace mixture::learner {

RewardNormalizer::RewardNormalizer(int num_streams, double gamma, bool first_std_is_mean)
    : gamma_(gamma), first_std_is_mean_(first_std_is_mean) {
  state_.accumulator.assign(num_streams, 0.0);
  state_.count.assign(num_streams, 0);
  state_.mean.assign(num_streams, 0.0);
  state_.m2.assign(num_streams, 0.0);
}

double RewardNormalizer::Std(int s) const {
  const int64_t n = state_.count[s];
  if (n == 0) return 0.0;
  if (n == 1) return first_std_is_mean_ ? state_.mean[s] : 1.0;  // QUIRK Q6 / its fix
  return std::sqrt(state_.m2[s] / static_cast<double>(n - 1));
}

void RewardNormalizer::Normalize(float* rewards, int64_t steps) {
  const int streams = num_streams();
  for (int64_t t = 0; t < steps; ++t) {
    for (int s = 0; s < streams; ++s) {
      float& r = rewards[t * streams + s];
      const double acc = gamma_ * state_.accumulator[s] + r;
      state_.accumulator[s] = acc;
      const int64_t n = ++state_.count[s];
      const double delta = acc - state_.mean[s];
      state_.mean[s] += delta / static_cast<double>(n);
      state_.m2[s] += delta * (acc - state_.mean[s]);
      r = static_cast<float>(r / (Std(s) + 1e-8));
    }
  }
}

Status RewardNormalizer::Restore(const State& state) {
  const size_t n = state_.count.size();
  if (state.accumulator.size() != n || state.count.size() != n || state.mean.size() != n ||
      state.m2.size() != n) {
    return InvalidArgumentError("reward normaliser state has the wrong number of streams (want " +
                                std::to_string(n) + ")");
  }
  state_ = state;
  return Status::Ok();
}

void ComputeGae(const float* rewards, const float* values, const uint8_t* terminals, int64_t steps,
                int num_envs, int num_agents, double gamma, double lambda, float* advantages,
                float* targets) {
  const int64_t row = static_cast<int64_t>(num_envs) * num_agents;
  std::vector<double> running(row, 0.0);
  for (int64_t t = steps - 1; t >= 0; --t) {
    for (int e = 0; e < num_envs; ++e) {
      const double not_terminal = terminals[t * num_envs + e] ? 0.0 : 1.0;
      for (int i = 0; i < num_agents; ++i) {
        const int64_t s = static_cast<int64_t>(e) * num_agents + i;
        const int64_t k = t * row + s;
        const double v_next = t + 1 < steps ? values[k + row] : 0.0;
        const double delta = rewards[k] + gamma * v_next * not_terminal - values[k];
        running[s] = delta + gamma * lambda * not_terminal * running[s];
        advantages[k] = static_cast<float>(running[s]);
        targets[k] = static_cast<float>(running[s] + values[k]);
      }
    }
  }
}

}  // namespace mixture::learner
