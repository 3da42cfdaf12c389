// Symmetry augmentation of demonstrations (docs/user-study.md, "Augmentation"): the eight
// symmetries of the square grid (the dihedral group D4: four rotations, each with or without a
// reflection) applied consistently to every position, every vision window and every move. The
// team's order, classes, messages and extra actions (capture / extinguish) are unchanged.
// Predator-Prey, Predator-Capture-Prey and SimpleFireCommander dynamics are symmetric, so an
// augmented episode is one the env could have played; FireCommander's wind is not rotated, so
// there the augmented episode keeps the observation/action pairs consistent but not the fire's
// spread statistics.
#pragma once

#include <vector>

#include "common/status.h"
#include "demo.pb.h"
#include "envs/env.h"
#include "core/env_spec.h"

namespace mixture::envs {

inline constexpr int kNumSymmetries = 8;  // symmetry 0 is the identity

// The image of cell `c` of an m x m grid under symmetry `s` (bits: 1 transpose, 2 mirror x,
// 4 mirror y, applied in that order).
Cell TransformCell(Cell c, int m, int s);
// The image of env action `a` (moves turn with the grid; stay and the extra action are kept).
int32_t TransformAction(int32_t a, int s);

// `episode` (recorded under `spec`, without comm slots) under symmetry `s`. Observations are
// decoded and re-encoded exactly as the env encodes them. InvalidArgument when an observation
// does not decode to a cell of the map.
StatusOr<proto::DemoEpisode> TransformEpisode(const core::EnvSpec& spec, const proto::DemoEpisode& episode,
                                              int s);

// Every episode under all eight symmetries, the originals first (8x the episodes).
StatusOr<std::vector<proto::DemoEpisode>> AugmentWithSymmetries(
    const core::EnvSpec& spec, const std::vector<proto::DemoEpisode>& episodes);

}  // namespace mixture::envs
