// Conformance harness run on every preset: sizes from the spec's §3 table, action ranges, the
// episode cap, determinism, auto-reset, and the comm wrapper's layout.
#include <cmath>
#include <map>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "common/rng.h"
#include "core/env_spec.h"
#include "envs/vector_env.h"

namespace mixture::envs {
namespace {

struct ClassSizes {
  std::string name;
  int count, obs, act, obs_comm;
};

// §3 of the reference spec (comm sizes: obs + 26 (N-1)), plus the user-study presets (§10.3).
const std::map<std::string, std::vector<ClassSizes>>& ExpectedSizes() {
  static const std::map<std::string, std::vector<ClassSizes>> table = {
      {"pp_easy", {{"predator", 3, 5, 5, 57}}},
      {"pp_medium", {{"predator", 6, 29, 5, 159}}},
      {"pp_hard", {{"predator", 10, 77, 5, 311}}},
      {"pcp_easy", {{"predator", 2, 6, 5, 58}, {"capture", 1, 2, 6, 54}}},
      {"pcp_medium", {{"predator", 3, 38, 5, 168}, {"capture", 3, 2, 6, 132}}},
      {"pcp_hard", {{"predator", 6, 102, 5, 336}, {"capture", 4, 2, 6, 236}}},
      {"fc_easy", {{"perception", 2, 38, 5, 90}, {"action", 1, 2, 6, 54}}},
      {"fc_medium", {{"perception", 3, 38, 5, 168}, {"action", 3, 2, 6, 132}}},
      {"fc_hard", {{"perception", 6, 102, 5, 336}, {"action", 4, 2, 6, 236}}},
      {"sfc_easy", {{"perception", 3, 38, 5, 142}, {"action", 2, 2, 6, 106}}},
      {"sfc_medium", {{"perception", 2, 38, 5, 116}, {"action", 2, 2, 6, 80}}},
      {"sfc_hard", {{"perception", 4, 102, 5, 310}, {"action", 5, 2, 6, 210}}},
  };
  return table;
}

const std::map<std::string, int>& ExpectedCaps() {
  static const std::map<std::string, int> caps = {
      {"pp_easy", 20},  {"pp_medium", 80},  {"pp_hard", 80},  {"pcp_easy", 40},
      {"pcp_medium", 80}, {"pcp_hard", 80}, {"fc_easy", 80},  {"fc_medium", 80},
      {"fc_hard", 80},  {"sfc_easy", 80},   {"sfc_medium", 80}, {"sfc_hard", 80}};
  return caps;
}

std::shared_ptr<const core::EnvSpec> Spec(const std::string& preset) {
  auto spec = core::MakeEnvSpec(preset);
  EXPECT_TRUE(spec.ok()) << spec.status().ToString();
  return *spec;
}

void RandomActions(const core::EnvSpec& spec, int num_envs, Rng& rng, std::vector<int32_t>* actions,
                   std::vector<int32_t>* messages) {
  const int n = spec.num_agents();
  for (int e = 0; e < num_envs; ++e) {
    for (int i = 0; i < n; ++i) {
      (*actions)[e * n + i] = static_cast<int32_t>(rng.UniformInt(spec.num_actions(i)));
      if (messages) (*messages)[e * n + i] = static_cast<int32_t>(rng.UniformInt(core::kCommSize));
    }
  }
}

class Conformance : public testing::TestWithParam<std::string> {};

TEST_P(Conformance, SizesMatchTheSpecTable) {
  auto spec = Spec(GetParam());
  const auto& expected = ExpectedSizes().at(GetParam());
  ASSERT_EQ(spec->num_classes(), static_cast<int>(expected.size()));
  int agent = 0;
  for (size_t c = 0; c < expected.size(); ++c) {
    EXPECT_EQ(spec->classes[c].name, expected[c].name);
    EXPECT_EQ(spec->classes[c].count, expected[c].count);
    EXPECT_EQ(spec->classes[c].obs_size, expected[c].obs);
    EXPECT_EQ(spec->classes[c].num_actions, expected[c].act);
    for (int k = 0; k < expected[c].count; ++k, ++agent) {
      EXPECT_EQ(spec->comm_obs_size(agent, core::kCommSize), expected[c].obs_comm);
      EXPECT_EQ(spec->agent_ids[agent], expected[c].name + std::to_string(k));
    }
  }
  EXPECT_EQ(spec->max_steps, ExpectedCaps().at(GetParam()));
}

TEST_P(Conformance, ObservationsAreWellFormedAndEpisodesRespectTheCap) {
  auto spec = Spec(GetParam());
  const int num_envs = 4;
  VectorEnv venv(spec, num_envs, 7);
  Rng rng(1);
  std::vector<int32_t> actions(num_envs * spec->num_agents());
  std::vector<int> steps_in_episode(num_envs, 0);
  int finished = 0;
  for (int step = 0; step < 2000; ++step) {
    RandomActions(*spec, num_envs, rng, &actions, nullptr);
    ASSERT_TRUE(venv.ValidateActions(actions.data(), nullptr).ok());
    venv.Step(actions.data());
    for (int e = 0; e < num_envs; ++e) {
      ++steps_in_episode[e];
      ASSERT_LE(steps_in_episode[e], spec->max_steps);
      if (venv.dones()[e]) {
        EXPECT_EQ(venv.episode_lengths()[e], steps_in_episode[e]);
        if (!venv.wons()[e]) {
          EXPECT_EQ(venv.episode_lengths()[e], spec->max_steps);
        }
        steps_in_episode[e] = 0;
        ++finished;
        EXPECT_EQ(venv.env(e).t(), 0);  // auto-reset
      }
    }
    const float* obs = venv.observations();
    for (int k = 0; k < num_envs * venv.team_obs_size(); ++k) {
      ASSERT_TRUE(std::isfinite(obs[k]));
      ASSERT_GE(obs[k], -1.0f);
      ASSERT_LE(obs[k], 1.0f);
    }
    for (int e = 0; e < num_envs; ++e) {
      for (int i = 0; i < spec->num_agents(); ++i) {
        const float* o = obs + e * venv.team_obs_size() + venv.agent_obs_offset(i);
        // Vision classes see themselves at the window centre of their own class channel.
        if (!spec->class_of(i).blind) {
          const int w = 2 * spec->vision + 1;
          const int centre = spec->agent_class[i] * w * w + spec->vision * w + spec->vision;
          EXPECT_EQ(o[2 + centre], 1.0f);
        }
      }
    }
  }
  EXPECT_GT(finished, 0);
}

TEST_P(Conformance, SameSeedSameTrajectoryDifferentSeedDifferent) {
  auto spec = Spec(GetParam());
  auto run = [&](uint64_t seed) {
    VectorEnv venv(spec, 3, seed);
    Rng rng(99);
    std::vector<int32_t> actions(3 * spec->num_agents());
    std::vector<float> trace;
    for (int step = 0; step < 300; ++step) {
      RandomActions(*spec, 3, rng, &actions, nullptr);
      venv.Step(actions.data());
      trace.insert(trace.end(), venv.observations(),
                   venv.observations() + 3 * venv.team_obs_size());
      trace.insert(trace.end(), venv.rewards(), venv.rewards() + 3 * spec->num_agents());
    }
    return trace;
  };
  EXPECT_EQ(run(5), run(5));
  EXPECT_NE(run(5), run(6));
}

TEST_P(Conformance, EnvCopiesGetDistinctSeeds) {
  auto spec = Spec(GetParam());
  VectorEnv venv(spec, 2, 3);
  const float* obs = venv.observations();
  const std::vector<float> a(obs, obs + venv.team_obs_size());
  const std::vector<float> b(obs + venv.team_obs_size(), obs + 2 * venv.team_obs_size());
  EXPECT_NE(a, b);
}

TEST_P(Conformance, OutOfRangeActionsAreRejected) {
  auto spec = Spec(GetParam());
  VectorEnv venv(spec, 1, 0, core::kCommSize);
  std::vector<int32_t> actions(spec->num_agents(), 0);
  std::vector<int32_t> messages(spec->num_agents(), 0);
  EXPECT_TRUE(venv.ValidateActions(actions.data(), messages.data()).ok());
  actions.back() = spec->num_actions(spec->num_agents() - 1);
  Status st = venv.ValidateActions(actions.data(), messages.data());
  EXPECT_FALSE(st.ok());
  EXPECT_NE(st.message().find(spec->agent_ids.back()), std::string::npos);
  actions.back() = 0;
  messages[0] = core::kCommSize;
  EXPECT_FALSE(venv.ValidateActions(actions.data(), messages.data()).ok());
  EXPECT_FALSE(venv.ValidateActions(actions.data(), nullptr).ok());
}

TEST_P(Conformance, CommWrapperSlotsCarryLastStepsMessages) {
  auto spec = Spec(GetParam());
  const int n = spec->num_agents();
  VectorEnv plain(spec, 1, 11);
  VectorEnv comm(spec, 1, 11, core::kCommSize);
  ASSERT_EQ(comm.team_obs_size(), plain.team_obs_size() + core::kCommSize * n * (n - 1));
  auto senders = core::CommSlotSenders(*spec);
  // At reset every slot holds message 0.
  for (int i = 0; i < n; ++i) {
    const float* o = comm.observations() + comm.agent_obs_offset(i);
    for (int s = 0; s < n - 1; ++s) EXPECT_EQ(o[s * core::kCommSize], 1.0f);
  }
  Rng rng(4);
  std::vector<int32_t> actions(n), messages(n);
  for (int step = 0; step < 200; ++step) {
    RandomActions(*spec, 1, rng, &actions, &messages);
    plain.Step(actions.data());
    comm.Step(actions.data(), messages.data());
    ASSERT_EQ(plain.dones()[0], comm.dones()[0]);
    for (int i = 0; i < n; ++i) {
      const float* o = comm.observations() + comm.agent_obs_offset(i);
      const float* p = plain.observations() + spec->obs_offset[i];
      for (int s = 0; s < n - 1; ++s) {
        const int expected = comm.dones()[0] ? 0 : messages[senders[i][s]];
        for (int k = 0; k < core::kCommSize; ++k) {
          ASSERT_EQ(o[s * core::kCommSize + k], k == expected ? 1.0f : 0.0f);
        }
      }
      for (int k = 0; k < spec->obs_size(i); ++k) ASSERT_EQ(o[(n - 1) * core::kCommSize + k], p[k]);
    }
  }
}

TEST_P(Conformance, InactiveEnvsAreNotSteppedAndRestartReplaysEpisodes) {
  auto spec = Spec(GetParam());
  const int n = spec->num_agents();
  VectorEnv venv(spec, 2, 21);
  std::vector<int32_t> actions(2 * n, 0);
  const std::vector<float> before(venv.observations() + venv.team_obs_size(),
                                  venv.observations() + 2 * venv.team_obs_size());
  const uint8_t active[2] = {1, 0};
  for (int k = 0; k < 5; ++k) venv.Step(actions.data(), nullptr, active);
  EXPECT_EQ(venv.env(1).t(), 0);
  EXPECT_EQ(venv.rewards()[n], 0.0f);
  EXPECT_EQ(std::vector<float>(venv.observations() + venv.team_obs_size(),
                               venv.observations() + 2 * venv.team_obs_size()), before);
  // Restarting at the current episodes reproduces the same start observations.
  const auto current = venv.current_episodes();
  VectorEnv replay(spec, 2, 21);
  replay.RestartEpisodes(current);
  EXPECT_EQ(std::vector<float>(replay.observations() + venv.team_obs_size(),
                               replay.observations() + 2 * venv.team_obs_size()), before);
}

INSTANTIATE_TEST_SUITE_P(AllPresets, Conformance, testing::ValuesIn(core::PresetNames()),
                         [](const testing::TestParamInfo<std::string>& info) {
                           return info.param;
                         });

TEST(EnvSpec, UnknownPresetAndBadOverridesAreRejected) {
  EXPECT_FALSE(core::MakeEnvSpec("pp_impossible").ok());
  EXPECT_NE(core::MakeEnvSpec("nope").status().message().find("pp_easy"), std::string::npos);
  EXPECT_FALSE(core::MakeEnvSpec("pp_easy", {.n_fires = 2}).ok());
  EXPECT_FALSE(core::MakeEnvSpec("fc_easy", {.n_fires = 100}).ok());
  auto fc = core::MakeEnvSpec("fc_medium", {.n_fires = 3});
  ASSERT_TRUE(fc.ok());
  EXPECT_EQ((*fc)->n_fires, 3);
}

TEST(EnvSpec, SortedOrderIsLexicographic) {
  auto spec = Spec("fc_medium");
  std::vector<std::string> sorted;
  for (int i : spec->sorted_agents) sorted.push_back(spec->agent_ids[i]);
  EXPECT_EQ(sorted, (std::vector<std::string>{"action0", "action1", "action2", "perception0",
                                              "perception1", "perception2"}));
}

TEST(EnvSpec, CommSlotsFollowSortedSlotNames) {
  auto spec = Spec("pcp_medium");  // predator0..2, capture0..2
  auto senders = core::CommSlotSenders(*spec);
  // Receiver predator0: other_capture_0..2 (agents 3,4,5) then other_predator_0..1 (1,2).
  EXPECT_EQ(senders[0], (std::vector<int>{3, 4, 5, 1, 2}));
  // Receiver capture1 (agent 4): other_capture_0, _1 = agents 3, 5; predators 0, 1, 2.
  EXPECT_EQ(senders[4], (std::vector<int>{3, 5, 0, 1, 2}));
}

}  // namespace
}  // namespace mixture::envs
