// Golden values of §13.2 for the reward normaliser and GAE, plus the team layout and the
// within-class permutations.
#include "learner/returns.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <set>

#include "core/env_spec.h"
#include "envs/vector_env.h"
#include "core/team_layout.h"

namespace mixture::learner {
namespace {

std::shared_ptr<const core::EnvSpec> Spec(const std::string& preset) {
  auto spec = core::MakeEnvSpec(preset);
  EXPECT_TRUE(spec.ok()) << spec.status().ToString();
  return *spec;
}

TEST(RewardNormalizerTest, GoldenValues) {
  RewardNormalizer norm(1);
  float r[4] = {-1.0f, -1.0f, -1.0f, -0.5f};
  norm.Normalize(r, 4);
  EXPECT_NEAR(r[0], 1.0, 1e-6);  // QUIRK Q6: divided by the mean on the first push
  EXPECT_NEAR(r[1], -1.428499, 1e-6);
  EXPECT_NEAR(r[2], -1.015173, 1e-6);
  EXPECT_NEAR(r[3], -0.461227, 1e-6);
}

TEST(RewardNormalizerTest, Q6FirstValueWithBothSettings) {
  // Two streams with first rewards of both signs; the second step onwards is the same.
  RewardNormalizer quirk(2, 0.99, /*first_std_is_mean=*/true);
  RewardNormalizer fixed(2, 0.99, /*first_std_is_mean=*/false);
  float q[4] = {-1.0f, 0.5f, -1.0f, 0.5f}, f[4] = {-1.0f, 0.5f, -1.0f, 0.5f};
  quirk.Normalize(q, 1);
  fixed.Normalize(f, 1);
  EXPECT_NEAR(q[0], 1.0, 1e-6);  // divided by the running mean: the sign flips
  EXPECT_NEAR(q[1], 1.0, 1e-6);
  EXPECT_DOUBLE_EQ(quirk.Std(0), -1.0);
  EXPECT_NEAR(f[0], -1.0, 1e-6);  // std treated as 1: passes through
  EXPECT_NEAR(f[1], 0.5, 1e-6);
  EXPECT_DOUBLE_EQ(fixed.Std(0), 1.0);
  quirk.Normalize(q + 2, 1);
  fixed.Normalize(f + 2, 1);
  EXPECT_EQ(q[2], f[2]);
  EXPECT_EQ(q[3], f[3]);
  EXPECT_NEAR(q[2], -1.428499, 1e-6);  // the golden sequence's second value
  EXPECT_EQ(quirk.state().m2, fixed.state().m2);
}

TEST(RewardNormalizerTest, StreamsAreIndependentAndPersistAcrossCalls) {
  RewardNormalizer both(2);
  float r[8] = {-1, 5, -1, 5, -1, 5, -0.5f, 5};  // [4 steps, 2 streams]
  both.Normalize(r, 2);
  both.Normalize(r + 4, 2);
  EXPECT_NEAR(r[6], -0.461227, 1e-6);
  RewardNormalizer single(1);
  float s[4] = {5, 5, 5, 5};
  single.Normalize(s, 4);
  for (int t = 0; t < 4; ++t) EXPECT_FLOAT_EQ(r[2 * t + 1], s[t]);
}

TEST(RewardNormalizerTest, SaveAndRestore) {
  RewardNormalizer a(2);
  float warm[6] = {1, 2, 3, 4, 5, 6};
  a.Normalize(warm, 3);
  RewardNormalizer b(2);
  ASSERT_TRUE(b.Restore(a.state()).ok());
  float x[2] = {0.5f, -2.0f}, y[2] = {0.5f, -2.0f};
  a.Normalize(x, 1);
  b.Normalize(y, 1);
  EXPECT_EQ(x[0], y[0]);
  EXPECT_EQ(x[1], y[1]);
  RewardNormalizer wrong(3);
  EXPECT_FALSE(wrong.Restore(a.state()).ok());
}

TEST(GaeTest, GoldenValues) {
  const float rewards[3] = {1, 0, 2};
  const float values[3] = {0.5f, 0.2f, 0.1f};
  const uint8_t terminals[3] = {0, 0, 1};
  float adv[3], targets[3];
  ComputeGae(rewards, values, terminals, 3, 1, 1, 0.99, 0.5, adv, targets);
  const double want_adv[3] = {1.113552, 0.8395, 1.9};
  const double want_targets[3] = {1.613552, 1.0395, 2.0};
  for (int t = 0; t < 3; ++t) {
    EXPECT_NEAR(adv[t], want_adv[t], 1e-6);
    EXPECT_NEAR(targets[t], want_targets[t], 1e-6);
  }
}

TEST(GaeTest, TerminalCutsTheTraceAndEnvsAreIndependent) {
  // [T = 4, E = 2, N = 1]; env 0 ends an episode at t = 1, env 1 never.
  const float rewards[8] = {1, 1, 1, 1, 1, 1, 1, 1};
  const float values[8] = {0, 0, 0, 0, 0, 0, 0, 0};
  const uint8_t terminals[8] = {0, 0, 1, 0, 0, 0, 0, 0};
  float adv[8], targets[8];
  ComputeGae(rewards, values, terminals, 4, 2, 1, 1.0, 1.0, adv, targets);
  EXPECT_FLOAT_EQ(adv[0 * 2 + 0], 2.0f);  // env 0: steps 0-1 form one episode
  EXPECT_FLOAT_EQ(adv[1 * 2 + 0], 1.0f);
  EXPECT_FLOAT_EQ(adv[2 * 2 + 0], 2.0f);  // steps 2-3: the rollout end does not bootstrap
  EXPECT_FLOAT_EQ(adv[0 * 2 + 1], 4.0f);
}

TEST(TeamLayoutTest, MatchesVectorEnvOffsets) {
  for (const std::string& preset : core::PresetNames()) {
    for (int comm : {0, core::kCommSize}) {
      auto spec = Spec(preset);
      envs::VectorEnv env(spec, 1, 0, comm);
      core::TeamLayout layout(*spec, comm);
      ASSERT_EQ(layout.team_obs_size(), env.team_obs_size()) << preset;
      for (int i = 0; i < layout.num_agents(); ++i) {
        EXPECT_EQ(layout.obs_offset(i), env.agent_obs_offset(i)) << preset << " agent " << i;
        EXPECT_EQ(layout.obs_size(i), env.agent_obs_size(i));
        EXPECT_EQ(layout.num_logits(i), comm + spec->num_actions(i));
      }
    }
  }
}

TEST(WithinClassPermuterTest, PermutesOnlyInsideClassBlocks) {
  auto spec = Spec("fc_hard");
  core::TeamLayout layout(*spec, 0);
  core::WithinClassPermuter permuter(layout, /*enabled=*/true, 7);
  std::set<std::vector<int>> seen;
  for (int draw = 0; draw < 50; ++draw) {
    const std::vector<int> order = permuter.Draw();
    ASSERT_EQ(order.size(), layout.sorted_agents().size());
    for (size_t p = 0; p < order.size(); ++p) {
      EXPECT_EQ(layout.agent_class(order[p]), layout.agent_class(layout.sorted_agents()[p]));
    }
    std::vector<int> sorted = order;
    std::sort(sorted.begin(), sorted.end());
    for (int i = 0; i < layout.num_agents(); ++i) EXPECT_EQ(sorted[i], i);
    seen.insert(order);
    const std::vector<int> others = permuter.DrawOthers(3);
    EXPECT_EQ(others.size(), order.size() - 1);
    EXPECT_EQ(std::count(others.begin(), others.end(), 3), 0);
  }
  EXPECT_GT(seen.size(), 40u);
  // Sorted order of FC: action agents (env 6..9) before perception agents (env 0..5).
  EXPECT_EQ(layout.agent_class(layout.sorted_agents()[0]), 1);
  core::WithinClassPermuter off(layout, /*enabled=*/false, 7);
  EXPECT_EQ(off.Draw(), layout.sorted_agents());
}

}  // namespace
}  // namespace mixture::learner
