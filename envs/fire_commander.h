// FireCommander (§2.5, with the simplified-FARSITE wildfire model of §2.5.1) and
// SimpleFireCommander (§2.6, the user-study variant with periodic random fire fronts).
// Perception agents see; action agents are blind and extinguish with action 5.
#pragma once

#include "envs/env.h"

namespace mixture::envs {

// Burning cells as a layer of the observation grid plus a count.
class FireEnvBase : public Env {
 public:
  explicit FireEnvBase(std::shared_ptr<const core::EnvSpec> spec);
  int num_burning() const { return num_burning_; }
  bool burning(int x, int y) const { return Layer(kFireChannel, x, y) != 0; }
  // Test hooks.
  void Ignite(int x, int y);
  void ClearFires();

 protected:
  static constexpr int kFireChannel = 2;
  void Extinguish(int x, int y);
  // Reseeds, places agents and the initial fires on distinct cells; returns the fire cells.
  const Cell* ResetAgentsAndFires(uint64_t seed);
  // Advances t, writes the burning-cell penalty to every agent, moves perception agents, then
  // for each action agent moves it or, on action 5, calls on_drop(agent, cell) when its cell
  // is burning (after extinguishing that cell).
  template <typename OnDrop>
  void StepAgents(const int32_t* actions, float* rewards, OnDrop on_drop);
  StepResult Finish() const;
  int n_perception_;
  int n_action_;
  int num_burning_ = 0;
  std::vector<Cell> starts_;
};

class FireCommander : public FireEnvBase {
 public:
  struct Particle {
    double x;
    double y;
  };

  explicit FireCommander(std::shared_ptr<const core::EnvSpec> spec);
  void Reset(uint64_t seed) override;
  StepResult Step(const int32_t* actions, float* rewards) override;

  const std::vector<Particle>& particles() const { return particles_; }
  // Test hooks: replace the particles; set every spread rate / wind value to a constant.
  void SetParticles(const std::vector<Particle>& particles) { particles_ = particles; }
  void SetUniformWeather(double spread_rate, double wind_speed, double wind_direction);

 private:
  void Propagate();

  std::vector<Particle> particles_;
  std::vector<double> spread_rate_;     // m x m, indexed [x * m + y]
  std::vector<double> wind_speed_;      // m
  std::vector<double> wind_direction_;  // m
};

class SimpleFireCommander : public FireEnvBase {
 public:
  explicit SimpleFireCommander(std::shared_ptr<const core::EnvSpec> spec);
  void Reset(uint64_t seed) override;
  StepResult Step(const int32_t* actions, float* rewards) override;
  const std::vector<Cell>& fronts() const { return fronts_; }

 private:
  std::vector<Cell> fronts_;
};

}  // namespace mixture::envs
