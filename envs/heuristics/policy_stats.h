// Episode statistics of simple reference policies (random, stay, heuristic) on a preset: the
// numbers `mixture envs stats` prints and docs/envs.md publishes (spec §2.9).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "common/status.h"
#include "core/env_spec.h"

namespace mixture::envs {

enum class ReferencePolicy { kRandom, kStay, kHeuristic };

StatusOr<ReferencePolicy> ParseReferencePolicy(const std::string& name);

struct LengthStats {
  double mean = 0, std = 0, median = 0, max = 0;
};
// Population std; median of an even count is the mean of the two middle values.
LengthStats Summarize(std::vector<double> values);

struct EpisodeStats {
  std::vector<double> lengths;  // one per episode
  double won_fraction = 0;
  // FireCommander only: mean burning cells after t steps, for t in kBurningCheckpoints
  // (episodes that ended earlier count with their final number of burning cells).
  std::vector<double> burning_cells;
};

inline const std::vector<int> kBurningCheckpoints = {1, 5, 10, 20, 40, 80};

// Runs `episodes` whole episodes; episode k uses Rng::DeriveSeed(seed, k) for the env and the
// policy. Calls `progress(done)` every 100 episodes when given.
EpisodeStats RunReferencePolicy(std::shared_ptr<const core::EnvSpec> spec, ReferencePolicy policy,
                                int episodes, uint64_t seed,
                                void (*progress)(int done, int total) = nullptr);

}  // namespace mixture::envs
