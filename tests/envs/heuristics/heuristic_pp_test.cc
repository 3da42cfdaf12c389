#include "envs/heuristics/heuristic_pp.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <string>
#include <vector>

#include "common/rng.h"
#include "envs/env.h"
#include "envs/heuristics/heuristic.h"
#include "envs/predator_prey.h"
#include "tests/envs/test_episodes.h"

namespace mixture::envs {
namespace {

std::shared_ptr<const core::EnvSpec> Spec(const std::string& preset) {
  auto spec = core::MakeEnvSpec(preset);
  EXPECT_TRUE(spec.ok()) << spec.status().ToString();
  return spec.value();
}

// Counts actions out of range or moving off the map.
int CountIllegal(const Env& env, const std::vector<int32_t>& actions) {
  int illegal = 0;
  const int m = env.spec().map_size;
  for (int i = 0; i < env.spec().num_agents(); ++i) {
    const int32_t a = actions[i];
    if (a < 0 || a >= env.spec().num_actions(i)) {
      ++illegal;
    } else if (a < 4) {
      const int x = env.agent_pos()[i].x + kDx[a];
      const int y = env.agent_pos()[i].y + kDy[a];
      illegal += (x < 0 || y < 0 || x >= m || y >= m) ? 1 : 0;
    }
  }
  return illegal;
}

struct EpisodeStats {
  double mean_length = 0.0;
  double win_rate = 0.0;
  int illegal = 0;
};

// Plays `episodes` episodes with the heuristic (or uniform random actions when false).
EpisodeStats Play(const std::string& preset, bool heuristic, int episodes) {
  const auto spec = Spec(preset);
  auto env = MakeEnv(spec);
  auto expert = MakeHeuristic(spec);
  Rng rng(7);
  std::vector<float> obs(spec->total_obs_size);
  std::vector<int32_t> actions(spec->num_agents());
  std::vector<float> rewards(spec->num_agents());
  EpisodeStats stats;
  for (int ep = 0; ep < episodes; ++ep) {
    env->Reset(Rng::DeriveSeed(123, ep));
    expert->Reset(Rng::DeriveSeed(456, ep));
    StepResult r;
    while (!r.done) {
      env->Observe(obs.data());
      if (heuristic) {
        expert->Act(obs.data(), actions.data());
        stats.illegal += CountIllegal(*env, actions);
      } else {
        for (int i = 0; i < spec->num_agents(); ++i) {
          actions[i] = static_cast<int32_t>(rng.UniformInt(spec->num_actions(i)));
        }
      }
      r = env->Step(actions.data(), rewards.data());
    }
    stats.mean_length += env->t();
    stats.win_rate += r.won ? 1.0 : 0.0;
  }
  stats.mean_length /= episodes;
  stats.win_rate /= episodes;
  return stats;
}

class HeuristicPresetTest : public ::testing::TestWithParam<std::string> {};

TEST_P(HeuristicPresetTest, WinsMuchFasterThanRandomWithLegalActions) {
  constexpr int kEpisodes = 200;
  const EpisodeStats expert = Play(GetParam(), true, kEpisodes);
  const EpisodeStats random = Play(GetParam(), false, kEpisodes);
  std::printf(
      "%s over %d episodes: heuristic mean length %.2f (win rate %.3f), random %.2f "
      "(win rate %.3f)\n",
      GetParam().c_str(), kEpisodes, expert.mean_length, expert.win_rate, random.mean_length,
      random.win_rate);
  EXPECT_EQ(expert.illegal, 0);
  EXPECT_LT(expert.mean_length, 0.6 * random.mean_length);
  EXPECT_GT(expert.win_rate, 0.9);
}

INSTANTIATE_TEST_SUITE_P(Presets, HeuristicPresetTest,
                         ::testing::Values("pp_easy", "pp_medium", "pp_hard", "pcp_easy",
                                           "pcp_medium", "pcp_hard"));

// Actions of one full episode.
std::vector<int32_t> Trajectory(const std::string& preset, uint64_t heuristic_seed) {
  const auto spec = Spec(preset);
  auto expert = MakeHeuristic(spec);
  return testing_util::HeuristicActions(spec, *expert, 99, heuristic_seed);
}

TEST(HeuristicPpTest, DeterministicForTheSameSeed) {
  for (const char* preset : {"pp_hard", "pcp_hard"}) {
    EXPECT_EQ(Trajectory(preset, 5), Trajectory(preset, 5)) << preset;
  }
}

TEST(HeuristicPpTest, PredatorThatSeesThePreyMovesTowardsIt) {
  const auto spec = Spec("pp_medium");
  PredatorPrey env(spec);
  env.Reset(1);
  // Predator 0 sees the prey to its right, predator 1 sees it below; the rest see nothing.
  env.SetAgentPositions({{5, 5}, {6, 4}, {0, 0}, {9, 0}, {0, 9}, {9, 9}});
  env.SetPrey({6, 5});
  std::vector<float> obs(spec->total_obs_size);
  env.Observe(obs.data());
  PredatorPreyHeuristic expert(spec);
  expert.Reset(3);
  std::vector<int32_t> actions(spec->num_agents());
  expert.Act(obs.data(), actions.data());
  EXPECT_EQ(actions[0], kRight);
  EXPECT_EQ(actions[1], kDown);
  // Shared memory: everyone heads for the known prey.
  EXPECT_EQ(actions[2], kRight);  // dx 6 >= dy 5
  EXPECT_EQ(actions[3], kDown);   // dx -3, dy 5
  EXPECT_EQ(actions[4], kRight);  // dx 6 >= |dy| 4
  EXPECT_EQ(actions[5], kUp);     // |dx| 3 < |dy| 4
}

TEST(HeuristicPpTest, CaptureAgentOnKnownPreyCaptures) {
  const auto spec = Spec("pcp_medium");  // 3 predators, 3 capture agents, v = 1
  PredatorCapture env(spec);
  env.Reset(1);
  env.SetAgentPositions({{4, 4}, {0, 0}, {9, 9}, {5, 4}, {5, 8}, {0, 4}});
  env.SetPrey({5, 4});
  std::vector<float> obs(spec->total_obs_size);
  env.Observe(obs.data());
  PredatorCaptureHeuristic expert(spec);
  expert.Reset(3);
  std::vector<int32_t> actions(spec->num_agents());
  expert.Act(obs.data(), actions.data());
  EXPECT_EQ(actions[0], kRight);
  EXPECT_EQ(actions[3], kInteract);  // on the prey
  EXPECT_EQ(actions[4], kUp);
  EXPECT_EQ(actions[5], kRight);
}

TEST(HeuristicPpTest, CaptureAgentThatDidNotMoveInfersThePrey) {
  const auto spec = Spec("pcp_medium");
  PredatorCapture env(spec);
  env.Reset(1);
  // No predator sees the prey; capture agent 0 stands on it.
  env.SetAgentPositions({{0, 0}, {9, 0}, {0, 9}, {5, 5}, {2, 7}, {7, 2}});
  env.SetPrey({5, 5});
  PredatorCaptureHeuristic expert(spec);
  expert.Reset(3);
  std::vector<float> obs(spec->total_obs_size);
  std::vector<int32_t> actions(spec->num_agents());
  std::vector<float> rewards(spec->num_agents());
  env.Observe(obs.data());
  expert.Act(obs.data(), actions.data());  // exploring: cardinal moves only
  for (int i = 0; i < spec->num_agents(); ++i) EXPECT_LT(actions[i], kStay) << i;
  env.Step(actions.data(), rewards.data());  // capture agent 0 is frozen on the prey
  env.Observe(obs.data());
  expert.Act(obs.data(), actions.data());
  EXPECT_EQ(actions[3], kInteract);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(actions[i], DirectionTo(env.agent_pos()[i], {5, 5})) << i;
  }
  env.Step(actions.data(), rewards.data());
  EXPECT_TRUE(env.has_captured(0));
}

TEST(HeuristicPpTest, DecodeCoordInvertsTheEncoding) {
  for (int m : {5, 8, 10, 20}) {
    for (int c = 0; c < m; ++c) {
      const float p = static_cast<float>(c) * (2.0f / static_cast<float>(m - 1)) - 1.0f;
      EXPECT_EQ(DecodeCoord(p, m), c) << m;
    }
  }
}

}  // namespace
}  // namespace mixture::envs
