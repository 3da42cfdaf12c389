// Reward normalisation (§6.3) and generalised advantage estimation (§7.1) on plain float
// arrays. No torch. RewardNormalizer is not thread-safe; ComputeGae is a pure function.
#pragma once

#include <cstdint>
#include <vector>

#include "common/status.h"

namespace mixture::learner {

// Per stream (one per agent in the reference; use num_envs * N streams for several envs):
// acc = gamma * acc + r; push acc into Welford statistics; r_norm = r / (std + 1e-8), where std
// is the sample std (n - 1) when n >= 2. With one value pushed the std is undefined: QUIRK Q6
// (`first_std_is_mean`, the reference) uses the running mean, i.e. the first reward of a run is
// divided by itself and becomes ~+1 whatever its sign; the fix (false) uses 1, so the first
// reward passes through unscaled. State persists over the whole run and can be saved and
// restored as plain numbers (the flag is configuration, not state).
class RewardNormalizer {
 public:
  struct State {
    std::vector<double> accumulator;  // per stream
    std::vector<int64_t> count;
    std::vector<double> mean;
    std::vector<double> m2;  // sum of squared deviations
  };

  explicit RewardNormalizer(int num_streams, double gamma = 0.99, bool first_std_is_mean = true);

  int num_streams() const { return static_cast<int>(state_.count.size()); }
  // rewards [steps, num_streams] row-major, in time order; replaced by the normalised values.
  void Normalize(float* rewards, int64_t steps);
  // The current divisor's std term of `stream` (before the + 1e-8).
  double Std(int stream) const;

  const State& state() const { return state_; }
  // Fails with InvalidArgument if the sizes do not match num_streams().
  Status Restore(const State& state);

 private:
  double gamma_;
  bool first_std_is_mean_;
  State state_;
};

// GAE per (env, agent), backwards over time; a terminal step does not bootstrap and cuts the
// trace; the value after the last step is 0. rewards, values, advantages, targets:
// [steps, num_envs, num_agents] row-major; terminals: [steps, num_envs] (nonzero = terminal).
// targets = advantages + values.
void ComputeGae(const float* rewards, const float* values, const uint8_t* terminals, int64_t steps,
                int num_envs, int num_agents, double gamma, double lambda, float* advantages,
                float* targets);

}  // namespace mixture::learner
