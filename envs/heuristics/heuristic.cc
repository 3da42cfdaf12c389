#include "envs/heuristics/heuristic.h"

#include <cmath>

#include "envs/heuristics/heuristic_fc.h"
#include "envs/heuristics/heuristic_pp.h"

namespace mixture::envs {

std::unique_ptr<Heuristic> MakeHeuristic(std::shared_ptr<const core::EnvSpec> spec) {
  switch (spec->domain) {
    case core::Domain::kPredatorPrey:
      return std::make_unique<PredatorPreyHeuristic>(std::move(spec));
    case core::Domain::kPredatorCapture:
      return std::make_unique<PredatorCaptureHeuristic>(std::move(spec));
    case core::Domain::kFireCommander:
    case core::Domain::kSimpleFireCommander:
      return MakeFireCommanderHeuristic(std::move(spec));
  }
  return nullptr;
}

int DecodeCoord(float p, int map_size) {
  return static_cast<int>(std::lround((static_cast<double>(p) + 1.0) * (map_size - 1) / 2.0));
}

}  // namespace mixture::envs
