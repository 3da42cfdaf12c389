// Evaluator: runs a policy for N whole episodes with sampled actions (§5.1, §8.4: the reference
// never evaluates greedily), all episodes batched through one VectorEnv. Owns its policy copy;
// not thread-safe.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "common/status.h"
#include "core/env_spec.h"
#include "core/flat_weights.h"
#include "core/model_config.h"

namespace mixture::actor {

struct EvalResult {
  std::vector<double> lengths;  // steps to win (the cap for lost episodes), one per episode
  double mean_length = 0;
  double win_rate = 0;
};

struct ProtocolResult {            // §8.4: `repeats` evaluations of `episodes` episodes
  std::vector<double> repeat_means;
  double steps_to_win_mean = 0;    // mean of the per-repeat means
  double steps_to_win_std = 0;     // population std of the per-repeat means
  double win_rate = 0;
};

class Evaluator {
 public:
  Evaluator(std::shared_ptr<const core::EnvSpec> spec, const core::ModelConfig& model);
  ~Evaluator();

  Status SetWeights(const core::FlatWeights& weights);
  // `episodes` episodes, env e of the batch seeded from (seed, e).
  EvalResult Run(int episodes, uint64_t seed);
  ProtocolResult RunProtocol(int episodes, int repeats, uint64_t seed);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace mixture::actor
