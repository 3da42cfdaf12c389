// Predator-Prey (§2.3) and Predator-Capture-Prey (§2.4): one stationary prey; predators
// freeze on it; in PCP the blind capture agents must also capture (action 5) while on it.
#pragma once

#include "envs/env.h"

namespace mixture::envs {

class PredatorPrey : public Env {
 public:
  explicit PredatorPrey(std::shared_ptr<const core::EnvSpec> spec);
  void Reset(uint64_t seed) override;
  StepResult Step(const int32_t* actions, float* rewards) override;

  Cell prey() const { return prey_; }
  // Test hook: moves the prey.
  void SetPrey(Cell prey);

 private:
  int prey_channel_;
  Cell prey_;
  std::vector<Cell> starts_;
};

class PredatorCapture : public Env {
 public:
  explicit PredatorCapture(std::shared_ptr<const core::EnvSpec> spec);
  void Reset(uint64_t seed) override;
  StepResult Step(const int32_t* actions, float* rewards) override;

  Cell prey() const { return prey_; }
  bool has_captured(int capture_index) const { return captured_[capture_index] != 0; }
  void SetPrey(Cell prey);

 private:
  int n_predators_;
  int n_capture_;
  Cell prey_;
  std::vector<uint8_t> captured_;
  std::vector<Cell> starts_;
};

}  // namespace mixture::envs
