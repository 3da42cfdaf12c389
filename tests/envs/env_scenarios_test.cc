// Hand-written scenarios of spec §13.2: vision windows at corners, freezing and capture rules,
// FireCommander rewards and win check, and the fire-spread golden values.
#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "core/env_spec.h"
#include "envs/fire_commander.h"
#include "envs/predator_prey.h"

namespace mixture::envs {
namespace {

std::shared_ptr<const core::EnvSpec> Spec(const std::string& preset) { return *core::MakeEnvSpec(preset); }

template <typename E>
std::unique_ptr<E> Make(const std::string& preset, uint64_t seed = 0) {
  auto env = std::make_unique<E>(Spec(preset));
  env->Reset(seed);
  return env;
}

// Returns channel c of agent i's window as rows of 0/1 (rows y-v..y+v, columns x-v..x+v).
std::vector<std::vector<int>> Window(const Env& env, int agent, int channel) {
  std::vector<float> obs(env.spec().total_obs_size);
  env.Observe(obs.data());
  const int w = 2 * env.spec().vision + 1;
  const float* o = obs.data() + env.spec().obs_offset[agent] + 2 + channel * w * w;
  std::vector<std::vector<int>> rows(w, std::vector<int>(w));
  for (int r = 0; r < w; ++r)
    for (int c = 0; c < w; ++c) rows[r][c] = static_cast<int>(o[r * w + c]);
  return rows;
}

TEST(Vision, CornerWindowWithRadiusOneMarksOutsideCells) {
  auto env = Make<PredatorPrey>("pp_medium");
  env->SetAgentPositions({{0, 0}, {5, 5}, {5, 6}, {6, 5}, {6, 6}, {7, 7}});
  env->SetPrey({1, 1});
  EXPECT_EQ(Window(*env, 0, 2), (std::vector<std::vector<int>>{{1, 1, 1}, {1, 0, 0}, {1, 0, 0}}));
  EXPECT_EQ(Window(*env, 0, 0), (std::vector<std::vector<int>>{{0, 0, 0}, {0, 1, 0}, {0, 0, 0}}));
  EXPECT_EQ(Window(*env, 0, 1), (std::vector<std::vector<int>>{{0, 0, 0}, {0, 0, 0}, {0, 0, 1}}));
  std::vector<float> obs(env->spec().total_obs_size);
  env->Observe(obs.data());
  EXPECT_FLOAT_EQ(obs[0], -1.0f);
  EXPECT_FLOAT_EQ(obs[1], -1.0f);
}

TEST(Vision, CornerWindowWithRadiusTwoAtBottomRight) {
  auto env = Make<PredatorPrey>("pp_hard");
  std::vector<Cell> cells(10, {10, 10});
  cells[0] = {19, 19};
  cells[1] = {18, 17};
  env->SetAgentPositions(cells);
  env->SetPrey({0, 0});
  const auto outside = Window(*env, 0, 2);
  for (int r = 0; r < 5; ++r)
    for (int c = 0; c < 5; ++c) EXPECT_EQ(outside[r][c], (r > 2 || c > 2) ? 1 : 0);
  const auto predators = Window(*env, 0, 0);
  EXPECT_EQ(predators[2][2], 1);  // itself
  EXPECT_EQ(predators[0][1], 1);  // predator1 at dx = -1, dy = -2
  std::vector<float> obs(env->spec().total_obs_size);
  env->Observe(obs.data());
  EXPECT_FLOAT_EQ(obs[0], 1.0f);
  EXPECT_FLOAT_EQ(obs[1], 1.0f);
}

TEST(Vision, RadiusZeroHasNoBoundaryChannel) {
  auto env = Make<PredatorCapture>("pcp_easy");
  env->SetAgentPositions({{0, 0}, {4, 4}, {0, 0}});
  env->SetPrey({4, 4});
  std::vector<float> obs(env->spec().total_obs_size);
  env->Observe(obs.data());
  // predator0 at a corner: [pos, predator here, capture here, prey here, outside = 0].
  EXPECT_EQ(std::vector<float>(obs.begin(), obs.begin() + 6),
            (std::vector<float>{-1, -1, 1, 1, 0, 0}));
  // predator1 on the prey.
  EXPECT_EQ(std::vector<float>(obs.begin() + 6, obs.begin() + 12),
            (std::vector<float>{1, 1, 1, 0, 1, 0}));
  EXPECT_EQ(std::vector<float>(obs.begin() + 12, obs.end()), (std::vector<float>{-1, -1}));
}

TEST(PredatorPrey, PredatorOnPreyIsFrozenAndWinNeedsEveryone) {
  auto env = Make<PredatorPrey>("pp_easy");
  env->SetAgentPositions({{2, 2}, {1, 2}, {0, 0}});
  env->SetPrey({2, 2});
  float rewards[3];
  int32_t actions[3] = {kUp, kRight, kStay};
  StepResult r = env->Step(actions, rewards);
  EXPECT_EQ(env->agent_pos()[0], (Cell{2, 2}));  // frozen
  EXPECT_EQ(env->agent_pos()[1], (Cell{2, 2}));  // landed on the prey
  EXPECT_FLOAT_EQ(rewards[0], 0.0f);
  EXPECT_FLOAT_EQ(rewards[1], 0.0f);
  EXPECT_FLOAT_EQ(rewards[2], -0.05f);
  EXPECT_FALSE(r.done);
  int32_t to_prey[2][3] = {{kStay, kStay, kRight}, {kStay, kStay, kRight}};
  env->Step(to_prey[0], rewards);
  r = env->Step(to_prey[1], rewards);
  EXPECT_FALSE(r.done);  // (2,0) still not on the prey
  int32_t down[3] = {kStay, kStay, kDown};
  env->Step(down, rewards);
  r = env->Step(down, rewards);
  EXPECT_TRUE(r.done);
  EXPECT_TRUE(r.won);
  EXPECT_EQ(env->t(), 5);
}

TEST(PredatorPrey, OffMapMovesStayAndTimeoutAtCap) {
  auto env = Make<PredatorPrey>("pp_easy");
  env->SetAgentPositions({{0, 0}, {0, 1}, {0, 2}});
  env->SetPrey({4, 4});
  float rewards[3];
  int32_t left[3] = {kLeft, kLeft, kLeft};
  StepResult r;
  for (int t = 1; t <= 20; ++t) {
    r = env->Step(left, rewards);
    EXPECT_EQ(env->agent_pos()[0], (Cell{0, 0}));
    EXPECT_FLOAT_EQ(rewards[0], -0.05f);
    EXPECT_EQ(r.done, t == 20);
  }
  EXPECT_FALSE(r.won);
}

TEST(PredatorCapture, CaptureNeedsActionFiveOnALaterStep) {
  auto env = Make<PredatorCapture>("pcp_easy");
  env->SetAgentPositions({{2, 2}, {2, 2}, {1, 2}});
  env->SetPrey({2, 2});
  float rewards[3];
  int32_t step_on[3] = {kStay, kStay, kRight};
  EXPECT_FALSE(env->Step(step_on, rewards).done);
  EXPECT_EQ(env->agent_pos()[2], (Cell{2, 2}));
  EXPECT_FALSE(env->has_captured(0));  // walked on this step: cannot capture yet
  EXPECT_FLOAT_EQ(rewards[2], -0.05f);
  int32_t move_away[3] = {kStay, kStay, kLeft};
  EXPECT_FALSE(env->Step(move_away, rewards).done);
  EXPECT_EQ(env->agent_pos()[2], (Cell{2, 2}));  // capture agents on the prey never move
  EXPECT_FLOAT_EQ(rewards[2], -0.05f);
  int32_t capture[3] = {kStay, kStay, kInteract};
  StepResult r = env->Step(capture, rewards);
  EXPECT_TRUE(env->has_captured(0));
  EXPECT_FLOAT_EQ(rewards[2], 0.0f);
  EXPECT_TRUE(r.done);
  EXPECT_TRUE(r.won);
}

TEST(PredatorCapture, WinNeedsPredatorsOnThePreyToo) {
  auto env = Make<PredatorCapture>("pcp_easy");
  env->SetAgentPositions({{2, 2}, {0, 0}, {2, 2}});
  env->SetPrey({2, 2});
  float rewards[3];
  int32_t capture[3] = {kStay, kStay, kInteract};
  StepResult r = env->Step(capture, rewards);
  EXPECT_TRUE(env->has_captured(0));
  EXPECT_FALSE(r.done);
  int32_t idle[3] = {kStay, kStay, kInteract};
  env->Step(idle, rewards);
  EXPECT_FLOAT_EQ(rewards[2], 0.0f);  // already captured: 0
  EXPECT_FLOAT_EQ(rewards[1], -0.05f);
}

class FireScenario : public testing::Test {
 protected:
  void SetUp() override {
    env_ = Make<FireCommander>("fc_easy");
    env_->SetAgentPositions({{0, 0}, {4, 4}, {2, 2}});  // perception0, perception1, action0
    env_->ClearFires();
    env_->SetUniformWeather(1.0, 0.0, 0.0);  // U = 0: particles never move
  }
  std::unique_ptr<FireCommander> env_;
  float rewards_[3];
};

TEST_F(FireScenario, ExtinguishingALiveParticleRewardsActionAndPerception) {
  env_->Ignite(2, 2);
  env_->Ignite(3, 3);
  env_->SetParticles({{2.0, 2.0}});
  int32_t actions[3] = {kStay, kStay, kInteract};
  StepResult r = env_->Step(actions, rewards_);
  // Penalty uses the two cells burning before the step.
  EXPECT_FLOAT_EQ(rewards_[2], -0.2f + 10.0f);
  EXPECT_FLOAT_EQ(rewards_[0], -0.2f + 10.0f);
  EXPECT_FLOAT_EQ(rewards_[1], -0.2f + 10.0f);
  EXPECT_TRUE(env_->particles().empty());
  EXPECT_FALSE(r.done);
  EXPECT_EQ(env_->num_burning(), 1);
}

TEST_F(FireScenario, ExtinguishingACellWithoutParticleGivesNoBonus) {
  env_->Ignite(2, 2);
  env_->Ignite(0, 4);
  env_->SetParticles({{0.0, 4.0}});
  int32_t actions[3] = {kStay, kStay, kInteract};
  env_->Step(actions, rewards_);
  EXPECT_FLOAT_EQ(rewards_[2], -0.2f);
  EXPECT_FLOAT_EQ(rewards_[0], -0.2f);
  EXPECT_FALSE(env_->burning(2, 2));
  EXPECT_EQ(env_->particles().size(), 1u);
}

TEST_F(FireScenario, WinIsCheckedAfterPropagation) {
  env_->Ignite(2, 2);
  env_->Ignite(1, 1);
  env_->SetParticles({{2.0, 2.0}, {1.0, 1.0}});
  int32_t actions[3] = {kStay, kStay, kInteract};
  StepResult r = env_->Step(actions, rewards_);
  // Particle at (1,1) re-ignites its own cell during propagation: not won.
  EXPECT_FALSE(r.done);
  env_->SetAgentPositions({{0, 0}, {4, 4}, {1, 1}});
  r = env_->Step(actions, rewards_);
  EXPECT_TRUE(r.done);
  EXPECT_TRUE(r.won);
  EXPECT_FLOAT_EQ(rewards_[2], -0.1f + 10.0f);
}

TEST_F(FireScenario, FailedWaterDropHasNoPenaltyAndLastParticleStopsSpread) {
  env_->Ignite(4, 0);
  env_->SetParticles({});
  int32_t actions[3] = {kStay, kStay, kInteract};
  for (int t = 0; t < 10; ++t) {
    env_->Step(actions, rewards_);
    EXPECT_FLOAT_EQ(rewards_[2], -0.1f);
  }
  EXPECT_EQ(env_->num_burning(), 1);
}

TEST(FireSpread, MovingParticleIgnitesTheTruncatedCell) {
  auto env = Make<FireCommander>("fc_medium");
  env->ClearFires();
  env->Ignite(5, 5);
  env->SetParticles({{5.0, 5.0}});
  env->SetUniformWeather(2.0, 4.0, 0.0);  // theta = 0: moves +y by C = 2 * 0.477510
  std::vector<int32_t> stay(6, kStay);
  float rewards[6];
  env->Step(stay.data(), rewards);
  ASSERT_EQ(env->particles().size(), 1u);
  EXPECT_NEAR(env->particles()[0].x, 5.0, 1e-12);
  EXPECT_NEAR(env->particles()[0].y, 5.0 + 2.0 * FireSpreadFactor(4.0), 1e-12);
  EXPECT_TRUE(env->burning(5, 5));
  EXPECT_TRUE(env->burning(5, 5 + static_cast<int>(2.0 * FireSpreadFactor(4.0))));
}

TEST(FireSpread, SpreadFactorGoldenValues) {
  const std::vector<std::pair<double, double>> golden = {
      {-5, 0.370189}, {-3, 0.453185}, {-1, 0.366754}, {0, 0.0},     {0.5, 0.288337},
      {1, 0.359258},  {2, 0.427694},  {4, 0.477510},  {8, 0.497443}};
  for (auto [u, c] : golden) EXPECT_NEAR(FireSpreadFactor(u), c, 1e-6) << "U = " << u;
}

TEST(SimpleFireCommander, FrontsMoveEveryPeriodAndReigniteCells) {
  auto env = Make<SimpleFireCommander>("sfc_easy", 3);
  ASSERT_EQ(env->fronts().size(), 1u);
  std::vector<int32_t> stay(env->spec().num_agents(), kStay);
  std::vector<float> rewards(env->spec().num_agents());
  for (int t = 1; t <= 36; ++t) {
    const int before = env->num_burning();
    env->Step(stay.data(), rewards.data());
    EXPECT_FLOAT_EQ(rewards[0], -0.1f * before);
    if (t % 12 != 0) {
      EXPECT_EQ(env->num_burning(), before);  // fronts move only every 12 steps
    }
    for (const Cell& f : env->fronts()) EXPECT_TRUE(env->burning(f.x, f.y));
  }
}

}  // namespace
}  // namespace mixture::envs
