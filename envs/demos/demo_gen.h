// Synthetic demonstration generation (§4.5): the domain's expert heuristic plays whole episodes
// in one environment until the cumulative step count reaches a target. Thread-safe (each call
// owns its env and heuristic).
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <vector>

#include "common/status.h"
#include "demo.pb.h"
#include "core/env_spec.h"

namespace mixture::envs {

// Called with (steps recorded so far, whole episodes recorded so far).
using DemoProgressFn = std::function<void(int64_t steps, int64_t episodes)>;

// Every this many steps GenerateDemos reports progress (and once at the end).
inline constexpr int64_t kDemoProgressInterval = 1000;

// Plays MakeHeuristic(spec) episodes until at least `min_steps` steps are recorded; episode k
// seeds both the env and the heuristic with Rng::DeriveSeed(seed, k). Each episode holds the
// observation before every action (no comm), the actions, its length and whether it was won.
// Same spec and seed, same episodes. InvalidArgument when min_steps < 1; Internal when the
// heuristic emits an action outside the class's range.
StatusOr<std::vector<proto::DemoEpisode>> GenerateDemos(std::shared_ptr<const core::EnvSpec> spec,
                                                        int64_t min_steps, uint64_t seed,
                                                        const DemoProgressFn& progress = nullptr);

}  // namespace mixture::envs
