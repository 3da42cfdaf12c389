// Tests of the FireCommander expert (§4.3): the belief smoothing golden values (§13.2),
// legality, determinism, scenario behaviour and episode statistics against random play.
#include "envs/heuristics/heuristic_fc.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "common/rng.h"
#include "envs/env.h"
#include "envs/fire_commander.h"
#include "tests/envs/test_episodes.h"

namespace mixture::envs {
namespace {

std::shared_ptr<const core::EnvSpec> Spec(const std::string& preset) {
  auto spec = core::MakeEnvSpec(preset);
  EXPECT_TRUE(spec.ok()) << preset;
  return *spec;
}

TEST(GaussianSmoothMirrorTest, CentreImpulse7x7) {
  std::vector<double> in(49, 0.0), out;
  in[3 * 7 + 3] = 1.0;
  GaussianSmoothMirror(in, 7, 7, &out);
  EXPECT_NEAR(out[3 * 7 + 3], 0.618694, 1e-6);
  const double row[7] = {0.0, 0.000208, 0.083731, 0.618694, 0.083731, 0.000208, 0.0};
  for (int x = 0; x < 7; ++x) EXPECT_NEAR(out[3 * 7 + x], row[x], 1e-6) << x;
  for (int y = 0; y < 7; ++y) EXPECT_NEAR(out[y * 7 + 3], row[y], 1e-6) << y;
}

TEST(GaussianSmoothMirrorTest, CornerImpulse5x5Mirrors) {
  std::vector<double> in(25, 0.0), out;
  in[0] = 1.0;
  GaussianSmoothMirror(in, 5, 5, &out);
  EXPECT_NEAR(out[0], 0.797487, 1e-6);
  EXPECT_NEAR(out[1], 0.095298, 1e-6);
  EXPECT_NEAR(out[5], 0.095298, 1e-6);
  EXPECT_NEAR(out[6], 0.011388, 1e-6);
}

TEST(GaussianSmoothMirrorTest, KeepsConstantsAndNonSquareShapes) {
  std::vector<double> in(6 * 4, 0.1), out;
  GaussianSmoothMirror(in, 6, 4, &out);
  for (double v : out) EXPECT_NEAR(v, 0.1, 1e-15);
  std::vector<double> ones(8 * 8, 1.0);
  GaussianSmoothMirror(ones, 8, 8, &out);
  for (double v : out) EXPECT_NEAR(v, 1.0, 1e-15);
}

struct EpisodeStats {
  std::vector<int> lengths;
  int wins = 0;
  double mean() const {
    double s = 0.0;
    for (int l : lengths) s += l;
    return s / static_cast<double>(lengths.size());
  }
  double stddev() const {
    const double m = mean();
    double s = 0.0;
    for (int l : lengths) s += (l - m) * (l - m);
    return std::sqrt(s / static_cast<double>(lengths.size()));
  }
  double median() const {
    std::vector<int> v = lengths;
    std::sort(v.begin(), v.end());
    const size_t n = v.size();
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
  }
  int max() const { return *std::max_element(lengths.begin(), lengths.end()); }
  double win_fraction() const { return wins / static_cast<double>(lengths.size()); }
};

// Plays `episodes` episodes with the heuristic (or uniform random actions) and checks
// that every action is legal (perception agents never stay).
EpisodeStats Play(const std::string& preset, int episodes, bool heuristic, uint64_t seed) {
  auto spec = Spec(preset);
  auto env = MakeEnv(spec);
  auto expert = MakeFireCommanderHeuristic(spec);
  Rng rng(seed);
  std::vector<float> obs(spec->total_obs_size);
  std::vector<int32_t> actions(spec->num_agents());
  std::vector<float> rewards(spec->num_agents());
  EpisodeStats stats;
  for (int e = 0; e < episodes; ++e) {
    env->Reset(Rng::DeriveSeed(seed, 2 * e));
    expert->Reset(Rng::DeriveSeed(seed, 2 * e + 1));
    StepResult r;
    while (!r.done) {
      env->Observe(obs.data());
      if (heuristic) expert->Act(obs.data(), actions.data());
      for (int i = 0; i < spec->num_agents(); ++i) {
        if (!heuristic) actions[i] = static_cast<int32_t>(rng.UniformInt(spec->num_actions(i)));
        EXPECT_GE(actions[i], 0);
        EXPECT_LT(actions[i], spec->num_actions(i));
        if (heuristic && spec->class_of(i).name == "perception") {
          EXPECT_NE(actions[i], kStay);
        }
      }
      r = env->Step(actions.data(), rewards.data());
    }
    stats.lengths.push_back(env->t());
    stats.wins += r.won;
  }
  std::printf("%-10s %-9s episodes %d: mean %.2f std %.2f median %.1f max %d win %.3f\n",
              preset.c_str(), heuristic ? "heuristic" : "random", episodes, stats.mean(),
              stats.stddev(), stats.median(), stats.max(), stats.win_fraction());
  return stats;
}

class HeuristicVsRandomTest : public testing::TestWithParam<std::string> {};

TEST_P(HeuristicVsRandomTest, LegalAndBetterThanRandom) {
  constexpr int kEpisodes = 200;
  const EpisodeStats expert = Play(GetParam(), kEpisodes, true, 7);
  const EpisodeStats random = Play(GetParam(), kEpisodes, false, 7);
  EXPECT_LT(expert.mean(), random.mean());
  EXPECT_GT(expert.win_fraction(), random.win_fraction());
}

INSTANTIATE_TEST_SUITE_P(Presets, HeuristicVsRandomTest,
                         testing::Values("fc_easy", "fc_medium", "fc_hard", "sfc_easy"));

TEST(FireCommanderHeuristicTest, FarBetterThanRandomOnEasyAndMedium) {
  constexpr int kEpisodes = 200;
  for (const char* preset : {"fc_easy", "fc_medium"}) {
    const EpisodeStats expert = Play(preset, kEpisodes, true, 11);
    const EpisodeStats random = Play(preset, kEpisodes, false, 11);
    EXPECT_GT(expert.win_fraction(), 0.9) << preset;
    EXPECT_GT(expert.win_fraction(), random.win_fraction() + 0.3) << preset;
    EXPECT_LT(expert.mean(), 0.6 * random.mean()) << preset;
  }
}

// Runs one episode and returns every team action taken.
std::vector<int32_t> Trajectory(const std::string& preset, uint64_t env_seed, uint64_t seed) {
  auto spec = Spec(preset);
  auto expert = MakeFireCommanderHeuristic(spec);
  return testing_util::HeuristicActions(spec, *expert, env_seed, seed);
}

TEST(FireCommanderHeuristicTest, SameSeedSameActions) {
  // fc_hard samples joint perception actions (4^6 > 100 combinations).
  for (uint64_t s = 0; s < 5; ++s) {
    EXPECT_EQ(Trajectory("fc_hard", 100 + s, s), Trajectory("fc_hard", 100 + s, s));
    EXPECT_EQ(Trajectory("sfc_easy", 100 + s, s), Trajectory("sfc_easy", 100 + s, s));
  }
}

// fc_medium with a single fire at (4, 4) seen by perception0 at (4, 5), no particles.
class FireScenarioTest : public testing::Test {
 protected:
  FireScenarioTest()
      : spec_(Spec("fc_medium")), env_(spec_), expert_(MakeFireCommanderHeuristic(spec_)) {
    env_.Reset(1);
    expert_->Reset(1);
    env_.ClearFires();
    env_.SetParticles({});
    env_.Ignite(4, 4);
  }
  std::vector<int32_t> Act(const std::vector<Cell>& cells) {
    env_.SetAgentPositions(cells);
    std::vector<float> obs(spec_->total_obs_size);
    env_.Observe(obs.data());
    std::vector<int32_t> actions(spec_->num_agents());
    expert_->Act(obs.data(), actions.data());
    return actions;
  }
  std::shared_ptr<const core::EnvSpec> spec_;
  FireCommander env_;
  std::unique_ptr<Heuristic> expert_;
};

TEST_F(FireScenarioTest, ActionAgentOnVisibleFireExtinguishes) {
  // Perception agents 0..2, then action agents 3..5.
  const auto actions = Act({{4, 5}, {0, 0}, {9, 9}, {4, 4}, {0, 9}, {9, 0}});
  EXPECT_EQ(actions[3], kInteract);
  std::vector<float> rewards(spec_->num_agents());
  const StepResult r = env_.Step(actions.data(), rewards.data());
  EXPECT_FALSE(env_.burning(4, 4));
  EXPECT_TRUE(r.won);
}

TEST_F(FireScenarioTest, NearestActionAgentHeadsToVisibleFire) {
  const auto actions = Act({{4, 5}, {0, 0}, {9, 9}, {4, 8}, {0, 9}, {9, 0}});
  EXPECT_EQ(actions[3], kUp);
  for (int j = 3; j < 6; ++j) EXPECT_NE(actions[j], kInteract);
}

}  // namespace
}  // namespace mixture::envs
