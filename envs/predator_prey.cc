#include "envs/predator_prey.h"

#include "common/logging.h"

namespace mixture::envs {
namespace {
constexpr float kTimeReward = -0.05f;
}  // namespace

PredatorPrey::PredatorPrey(std::shared_ptr<const core::EnvSpec> spec)
    : Env(std::move(spec)), prey_channel_(1), starts_(spec_->num_agents() + 1) {}

void PredatorPrey::SetPrey(Cell prey) {
  Layer(prey_channel_, prey_.x, prey_.y) = 0;
  prey_ = prey;
  Layer(prey_channel_, prey_.x, prey_.y) = 1;
}

void PredatorPrey::Reset(uint64_t seed) {
  rng_.Seed(seed);
  t_ = 0;
  const int n = spec_->num_agents();
  DrawDistinctCells(n + 1, starts_.data());
  PlaceAgents(starts_.data());
  ClearLayer(prey_channel_);
  prey_ = starts_[n];
  Layer(prey_channel_, prey_.x, prey_.y) = 1;
}

StepResult PredatorPrey::Step(const int32_t* actions, float* rewards) {
  ++t_;
  bool all_on_prey = true;
  for (int i = 0; i < spec_->num_agents(); ++i) {
    MIXTURE_CHECK(actions[i] >= 0 && actions[i] < 5);
    if (pos_[i] == prey_) {
      rewards[i] = 0.0f;  // frozen on the prey
      continue;
    }
    Move(i, actions[i]);
    const bool on_prey = pos_[i] == prey_;
    rewards[i] = on_prey ? 0.0f : kTimeReward;
    all_on_prey = all_on_prey && on_prey;
  }
  StepResult r;
  r.won = all_on_prey;
  r.done = r.won || t_ >= spec_->max_steps;
  return r;
}

PredatorCapture::PredatorCapture(std::shared_ptr<const core::EnvSpec> spec)
    : Env(std::move(spec)),
      n_predators_(spec_->classes[0].count),
      n_capture_(spec_->classes[1].count),
      captured_(n_capture_, 0),
      starts_(spec_->num_agents() + 1) {}

void PredatorCapture::SetPrey(Cell prey) {
  Layer(2, prey_.x, prey_.y) = 0;
  prey_ = prey;
  Layer(2, prey_.x, prey_.y) = 1;
}

void PredatorCapture::Reset(uint64_t seed) {
  rng_.Seed(seed);
  t_ = 0;
  const int n = spec_->num_agents();
  DrawDistinctCells(n + 1, starts_.data());
  PlaceAgents(starts_.data());
  ClearLayer(2);
  prey_ = starts_[n];
  Layer(2, prey_.x, prey_.y) = 1;
  std::fill(captured_.begin(), captured_.end(), 0);
}

StepResult PredatorCapture::Step(const int32_t* actions, float* rewards) {
  ++t_;
  bool done = true;
  for (int i = 0; i < n_predators_; ++i) {
    MIXTURE_CHECK(actions[i] >= 0 && actions[i] < 5);
    rewards[i] = kTimeReward;
    if (pos_[i] != prey_) Move(i, actions[i]);
    if (pos_[i] == prey_) {
      rewards[i] = 0.0f;
    } else {
      done = false;
    }
  }
  for (int k = 0; k < n_capture_; ++k) {
    const int i = n_predators_ + k;
    MIXTURE_CHECK(actions[i] >= 0 && actions[i] < 6);
    rewards[i] = kTimeReward;
    if (pos_[i] == prey_) {
      if (captured_[k]) {
        rewards[i] = 0.0f;
      } else if (actions[i] == kInteract) {
        captured_[k] = 1;
        rewards[i] = 0.0f;  // capture_reward
      }
    } else {
      Move(i, actions[i]);  // 4 and 5 do nothing off the prey
    }
    done = done && captured_[k];
  }
  StepResult r;
  r.won = done;
  r.done = r.won || t_ >= spec_->max_steps;
  return r;
}

}  // namespace mixture::envs
