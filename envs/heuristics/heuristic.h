// Heuristic: a centralised expert (§4) that reads every agent's encoded observation each step
// and keeps a shared per-episode memory. Acts only through the observations (positions are
// decoded from the normalised `pos`). Each owns its RNG; same seed, same actions.
// Not thread-safe.
#pragma once

#include <cstdint>
#include <memory>

#include "core/env_spec.h"

namespace mixture::envs {

class Heuristic {
 public:
  virtual ~Heuristic() = default;
  // Clears the episode memory and reseeds the heuristic's RNG. Call at every episode start.
  virtual void Reset(uint64_t seed) = 0;
  // `obs`: the team observation without comm (spec.total_obs_size floats, env order);
  // writes one environment action per agent (env order).
  virtual void Act(const float* obs, int32_t* actions) = 0;
};

// The expert of the spec's domain: PP §4.1, PCP §4.2, FC and SFC §4.3.
std::unique_ptr<Heuristic> MakeHeuristic(std::shared_ptr<const core::EnvSpec> spec);

// Decodes a normalised position coordinate p = 2c/(m-1) - 1 back to the integer c.
int DecodeCoord(float p, int map_size);

}  // namespace mixture::envs
