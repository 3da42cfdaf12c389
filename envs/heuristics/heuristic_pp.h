// The Predator-Prey (§4.1) and Predator-Capture-Prey (§4.2) experts. Both remember which
// cells the predators have seen and where prey is known, chase the nearest known prey and
// otherwise explore (envs/heuristics/explore.h). Each owns its RNG and memory; not thread-safe.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "common/rng.h"
#include "envs/env.h"
#include "envs/heuristics/explore.h"
#include "envs/heuristics/heuristic.h"

namespace mixture::envs {

// Memory and helpers shared by the two prey experts: the m x m `seen` and `prey_known`
// masks, the decoded predator positions, the episode RNG and the explorer.
class PreyHeuristicBase : public Heuristic {
 protected:
  // `prey_channel`: index of the prey channel in a predator's vision window.
  PreyHeuristicBase(std::shared_ptr<const core::EnvSpec> spec, int prey_channel);

  // Clears the memory and reseeds the RNG.
  void ResetMemory(uint64_t seed);
  // Position of `agent` decoded from its normalised `pos` (first two floats of its slice).
  Cell DecodePos(const float* obs, int agent) const;
  // Decodes the predators' positions and marks their windows seen / prey known (steps 1-2).
  void ObservePredators(const float* obs);
  bool AnyPreyKnown() const;
  // Nearest known prey cell (Manhattan; ties: first in row-major order). Precondition:
  // AnyPreyKnown().
  Cell NearestPrey(Cell from) const;
  // Every predator (agents 0..n_predators-1) moves towards its nearest known prey.
  void ChasePrey(int32_t* actions) const;
  // Predators explore with their vision radius.
  void ExplorePredators(int32_t* actions);

  std::shared_ptr<const core::EnvSpec> spec_;
  int m_;
  int v_;
  int n_predators_;
  int prey_channel_;
  Rng rng_;
  std::vector<uint8_t> seen_;
  std::vector<uint8_t> prey_known_;
  std::vector<Cell> predators_;
  Explorer explorer_;
};

// §4.1: predators chase the nearest known prey, else explore.
class PredatorPreyHeuristic : public PreyHeuristicBase {
 public:
  explicit PredatorPreyHeuristic(std::shared_ptr<const core::EnvSpec> spec);
  void Reset(uint64_t seed) override;
  void Act(const float* obs, int32_t* actions) override;
};

// §4.2: as PP for the predators; blind capture agents infer prey from not having moved
// (they are frozen only on the prey), walk to the nearest known prey and capture (action 5)
// on it, or explore as if their vision radius were 0 over the cells the predators will see.
class PredatorCaptureHeuristic : public PreyHeuristicBase {
 public:
  explicit PredatorCaptureHeuristic(std::shared_ptr<const core::EnvSpec> spec);
  void Reset(uint64_t seed) override;
  void Act(const float* obs, int32_t* actions) override;

 private:
  // Step 1: a capture agent that did not move stands on prey; one that moved left a seen cell.
  void InferFromCaptures(const float* obs);
  void ExploreCaptures(const int32_t* predator_actions, int32_t* capture_actions);

  int n_capture_;
  bool has_last_ = false;
  std::vector<Cell> captures_;
  std::vector<Cell> last_captures_;
  std::vector<uint8_t> seen_after_;  // seen' of step 4
};

}  // namespace mixture::envs
