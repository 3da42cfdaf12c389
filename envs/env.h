// Env: one environment copy (a whole agent team) with its own episode state and RNG.
// Subclasses implement the three domains of the spec. Not thread-safe; cheap to step
// (a step allocates nothing). Create through MakeEnv.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "common/rng.h"
#include "core/env_spec.h"

namespace mixture::envs {

struct StepResult {
  bool done = false;  // win or cap reached
  bool won = false;   // the domain's win condition held
};

struct Cell {
  int x = 0;
  int y = 0;
  bool operator==(const Cell& o) const { return x == o.x && y == o.y; }
  bool operator!=(const Cell& o) const { return !(*this == o); }
};

// Action indices shared by all domains (§1.1).
enum Action : int32_t { kUp = 0, kRight = 1, kDown = 2, kLeft = 3, kStay = 4, kInteract = 5 };
inline constexpr int kDx[5] = {0, 1, 0, -1, 0};
inline constexpr int kDy[5] = {-1, 0, 1, 0, 0};

class Env {
 public:
  explicit Env(std::shared_ptr<const core::EnvSpec> spec);
  virtual ~Env() = default;
  Env(const Env&) = delete;
  Env& operator=(const Env&) = delete;

  const core::EnvSpec& spec() const { return *spec_; }
  int t() const { return t_; }
  const std::vector<Cell>& agent_pos() const { return pos_; }

  // Starts a new episode whose whole trajectory depends only on `seed` and the actions.
  virtual void Reset(uint64_t seed) = 0;
  // Applies one team action (env order, each in [0, num_actions)); writes one reward per agent.
  // Precondition: Reset was called and the episode is not done.
  virtual StepResult Step(const int32_t* actions, float* rewards) = 0;
  // Writes the encoded team observation (spec().total_obs_size floats, agents in env order).
  void Observe(float* out) const;

  // Test hooks: place agents (env order) at given cells; the observation grid follows.
  void SetAgentPositions(const std::vector<Cell>& cells);

 protected:
  bool InBounds(int x, int y) const { return x >= 0 && y >= 0 && x < m_ && y < m_; }
  // Moves agent `i` for a cardinal action if the destination is in the map.
  void Move(int i, int32_t action);
  // Places all agents at `cells` (env order), rebuilding the agent layers.
  void PlaceAgents(const Cell* cells);
  // Entity layers (prey / fire channels), 0 or 1 per cell.
  uint8_t& Layer(int channel, int x, int y) { return grid_[Index(channel, x, y)]; }
  uint8_t Layer(int channel, int x, int y) const { return grid_[Index(channel, x, y)]; }
  void ClearLayer(int channel);
  // Draws `count` distinct uniform cells.
  void DrawDistinctCells(int count, Cell* out);

  std::shared_ptr<const core::EnvSpec> spec_;
  int m_;
  int v_;
  int t_ = 0;
  Rng rng_;
  std::vector<Cell> pos_;           // agents, env order
  std::vector<int> agent_channel_;  // vision channel of each agent's class

 private:
  int Index(int c, int x, int y) const { return (c * padded_ + y + v_) * padded_ + x + v_; }

  int padded_;                      // m + 2v
  // channels x padded x padded cell counts: agent layers count agents (kept in step with pos_),
  // entity layers hold 0/1, the last layer is the outside-the-map border (v > 0 only).
  std::vector<uint8_t> grid_;
  std::vector<int> scratch_cells_;  // scratch for DrawDistinctCells
};

// Creates the env of the spec's domain.
std::unique_ptr<Env> MakeEnv(std::shared_ptr<const core::EnvSpec> spec);

// Fire spread factor C/R of the simplified FARSITE model for wind speed U (§2.5.1).
double FireSpreadFactor(double wind_speed);

}  // namespace mixture::envs
