#include "envs/fire_commander.h"

#include <algorithm>
#include <cmath>

#include "common/logging.h"

namespace mixture::envs {
namespace {
constexpr float kFirePenalty = -0.1f;
constexpr float kSourceBonus = 10.0f;
constexpr double kTwoPi = 6.283185307179586;
}  // namespace

FireEnvBase::FireEnvBase(std::shared_ptr<const core::EnvSpec> spec)
    : Env(std::move(spec)),
      n_perception_(spec_->classes[0].count),
      n_action_(spec_->num_classes() > 1 ? spec_->classes[1].count : 0),
      starts_(spec_->num_agents() + spec_->n_fires) {}

void FireEnvBase::Ignite(int x, int y) {
  uint8_t& cell = Layer(kFireChannel, x, y);
  num_burning_ += cell == 0;
  cell = 1;
}

void FireEnvBase::Extinguish(int x, int y) {
  uint8_t& cell = Layer(kFireChannel, x, y);
  num_burning_ -= cell != 0;
  cell = 0;
}

void FireEnvBase::ClearFires() {
  ClearLayer(kFireChannel);
  num_burning_ = 0;
}

const Cell* FireEnvBase::ResetAgentsAndFires(uint64_t seed) {
  rng_.Seed(seed);
  t_ = 0;
  const int n = spec_->num_agents();
  DrawDistinctCells(n + spec_->n_fires, starts_.data());
  PlaceAgents(starts_.data());
  ClearFires();
  for (int f = 0; f < spec_->n_fires; ++f) Ignite(starts_[n + f].x, starts_[n + f].y);
  return starts_.data() + n;
}

template <typename OnDrop>
void FireEnvBase::StepAgents(const int32_t* actions, float* rewards, OnDrop on_drop) {
  ++t_;
  const float base = kFirePenalty * static_cast<float>(num_burning_);
  const int n = spec_->num_agents();
  for (int i = 0; i < n; ++i) rewards[i] = base;
  for (int i = 0; i < n_perception_; ++i) {
    MIXTURE_CHECK(actions[i] >= 0 && actions[i] < 5);
    Move(i, actions[i]);
  }
  for (int i = n_perception_; i < n; ++i) {
    MIXTURE_CHECK(actions[i] >= 0 && actions[i] < 6);
    if (actions[i] != kInteract) {
      Move(i, actions[i]);
      continue;
    }
    const Cell c = pos_[i];
    if (!burning(c.x, c.y)) continue;  // failed water drop: no penalty
    Extinguish(c.x, c.y);
    on_drop(i, c);
  }
}

StepResult FireEnvBase::Finish() const {
  StepResult r;
  r.won = num_burning_ == 0;
  r.done = r.won || t_ >= spec_->max_steps;
  return r;
}

FireCommander::FireCommander(std::shared_ptr<const core::EnvSpec> spec)
    : FireEnvBase(std::move(spec)),
      spread_rate_(static_cast<size_t>(m_) * m_),
      wind_speed_(m_),
      wind_direction_(m_) {
  particles_.reserve(spec_->n_fires);
}

void FireCommander::Reset(uint64_t seed) {
  const Cell* fires = ResetAgentsAndFires(seed);
  particles_.clear();
  for (int f = 0; f < spec_->n_fires; ++f) {
    particles_.push_back({static_cast<double>(fires[f].x), static_cast<double>(fires[f].y)});
  }
  const double avg_speed = rng_.Uniform() * m_ / 5.0;
  const double avg_direction = rng_.Uniform() * kTwoPi;
  for (double& r : spread_rate_) r = rng_.Uniform(1e-15, 7.0);
  for (double& u : wind_speed_) u = rng_.Normal(avg_speed, 2.0);
  for (double& d : wind_direction_) d = rng_.Normal(avg_direction, 2.0);
}

void FireCommander::SetUniformWeather(double spread_rate, double wind_speed,
                                      double wind_direction) {
  std::fill(spread_rate_.begin(), spread_rate_.end(), spread_rate);
  std::fill(wind_speed_.begin(), wind_speed_.end(), wind_speed);
  std::fill(wind_direction_.begin(), wind_direction_.end(), wind_direction);
}

void FireCommander::Propagate() {
  const double hi = m_ - 1;
  for (Particle& p : particles_) {
    // Round half to even, as NumPy's round; clamp guards the last row/column.
    const int rx = std::clamp(static_cast<int>(std::nearbyint(p.x)), 0, m_ - 1);
    const int ry = std::clamp(static_cast<int>(std::nearbyint(p.y)), 0, m_ - 1);
    const double r = spread_rate_[static_cast<size_t>(rx) * m_ + ry];
    const double u = wind_speed_[rng_.UniformInt(m_)];
    const double theta = wind_direction_[rng_.UniformInt(m_)];
    const double c = r * FireSpreadFactor(u);
    p.x = std::clamp(p.x + c * std::sin(theta), 0.0, hi);
    p.y = std::clamp(p.y + c * std::cos(theta), 0.0, hi);
    Ignite(static_cast<int>(p.x), static_cast<int>(p.y));
  }
}

StepResult FireCommander::Step(const int32_t* actions, float* rewards) {
  bool source_hit = false;
  StepAgents(actions, rewards, [&](int agent, Cell c) {
    const size_t before = particles_.size();
    particles_.erase(std::remove_if(particles_.begin(), particles_.end(),
                                    [&](const Particle& p) {
                                      return static_cast<int>(p.x) == c.x &&
                                             static_cast<int>(p.y) == c.y;
                                    }),
                     particles_.end());
    if (particles_.size() < before) {
      rewards[agent] += kSourceBonus;
      source_hit = true;
    }
  });
  if (source_hit) {
    for (int i = 0; i < n_perception_; ++i) rewards[i] += kSourceBonus;
  }
  Propagate();
  return Finish();
}

SimpleFireCommander::SimpleFireCommander(std::shared_ptr<const core::EnvSpec> spec)
    : FireEnvBase(std::move(spec)) {
  fronts_.reserve(spec_->n_fires);
}

void SimpleFireCommander::Reset(uint64_t seed) {
  const Cell* fires = ResetAgentsAndFires(seed);
  fronts_.assign(fires, fires + spec_->n_fires);
}

StepResult SimpleFireCommander::Step(const int32_t* actions, float* rewards) {
  StepAgents(actions, rewards, [&](int, Cell c) {
    auto it = std::find(fronts_.begin(), fronts_.end(), c);
    if (it != fronts_.end()) fronts_.erase(it);
  });
  if (spec_->fire_period > 0 && t_ % spec_->fire_period == 0) {
    for (Cell& f : fronts_) {
      const int nx = f.x + static_cast<int>(rng_.UniformInt(3)) - 1;
      const int ny = f.y + static_cast<int>(rng_.UniformInt(3)) - 1;
      if (InBounds(nx, ny)) f = {nx, ny};
    }
  }
  for (const Cell& f : fronts_) Ignite(f.x, f.y);
  return Finish();
}

}  // namespace mixture::envs
