// The FireCommander expert (§4.3), used for both FireCommander and SimpleFireCommander
// presets (same observation layout): a shared fire belief map smoothed every step, an
// entropy-driven joint search for the perception agents kept on a leash around the action
// agents, and a fire-to-action-agent matching for the action agents.
#pragma once

#include <memory>
#include <vector>

#include "core/env_spec.h"
#include "envs/heuristics/heuristic.h"

namespace mixture::envs {

// Creates the FireCommander heuristic. Precondition: spec->domain is kFireCommander or
// kSimpleFireCommander.
std::unique_ptr<Heuristic> MakeFireCommanderHeuristic(std::shared_ptr<const core::EnvSpec> spec);

// scipy.ndimage.gaussian_filter(in, sigma=0.5) on a row-major height x width grid: separable
// 5-tap kernel (radius 2), rows (axis 0) first, then columns, with 'reflect' boundary
// handling (the edge sample is repeated). `out` is resized; it may not alias `in`.
void GaussianSmoothMirror(const std::vector<double>& in, int width, int height,
                          std::vector<double>* out);

}  // namespace mixture::envs
