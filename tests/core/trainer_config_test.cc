// TrainConfig ranges (docs/config.md): every field a file can set is refused, with its name,
// when it is NaN, infinite, negative where that makes no sense, or a size beyond its bound;
// the reference configs of every preset and method pass.
#include "core/trainer_config.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "core/env_spec.h"

namespace mixture::core {
namespace {

TEST(TrainerConfigRanges, EveryReferenceConfigPasses) {
  for (const std::string& preset : PresetNames()) {
    for (const char* method : {"mixture", "ma_gail", "nc_ma_gail", "bc_dc", "marl"}) {
      auto c = ReferenceTrainerConfig(preset, *ParseMethod(method));
      ASSERT_TRUE(c.ok()) << preset << " " << method;
      EXPECT_TRUE(ValidateTrainerConfig(*c).ok()) << preset << " " << method << ": "
                                                   << ValidateTrainerConfig(*c).ToString();
    }
  }
}

TEST(TrainerConfigRanges, BadValuesAreRefusedNamingTheField) {
  const double nan = std::nan(""), inf = std::numeric_limits<double>::infinity();
  const int big = std::numeric_limits<int>::max();
  struct Bad {
    const char* field;
    std::function<void(TrainerConfig&)> set;
  };
  const std::vector<Bad> bad = {
      {"lr", [&](TrainerConfig& c) { c.lr = nan; }},
      {"lr", [&](TrainerConfig& c) { c.lr = -1e-3; }},
      {"lr", [&](TrainerConfig& c) { c.lr = inf; }},
      {"critic_lr", [&](TrainerConfig& c) { c.critic_lr = nan; }},
      {"discriminator_lr", [&](TrainerConfig& c) { c.discriminator_lr = 0; }},
      {"gamma", [&](TrainerConfig& c) { c.gamma = nan; }},
      {"gamma", [&](TrainerConfig& c) { c.gamma = 1.5; }},
      {"gae_lambda", [&](TrainerConfig& c) { c.gae_lambda = -0.1; }},
      {"clip", [&](TrainerConfig& c) { c.clip = nan; }},
      {"clip", [&](TrainerConfig& c) { c.clip = 0; }},
      {"value_coef", [&](TrainerConfig& c) { c.value_coef = inf; }},
      {"grad_clip", [&](TrainerConfig& c) { c.grad_clip = nan; }},
      {"bc_weight", [&](TrainerConfig& c) { c.bc_weight = -1; }},
      {"num_envs", [&](TrainerConfig& c) { c.num_envs = big; }},
      {"num_envs", [&](TrainerConfig& c) { c.num_envs = 0; }},
      {"rollout_steps", [&](TrainerConfig& c) { c.rollout_steps = big; }},
      {"segment_length", [&](TrainerConfig& c) { c.segment_length = big; }},
      {"epochs", [&](TrainerConfig& c) { c.epochs = big; }},
      {"minibatch_segments", [&](TrainerConfig& c) { c.minibatch_segments = big; }},
      {"eval_episodes", [&](TrainerConfig& c) { c.eval_episodes = big; }},
      {"final_repeats", [&](TrainerConfig& c) { c.final_repeats = big; }},
      {"demo_steps", [&](TrainerConfig& c) { c.demo_steps = int64_t{1} << 40; }},
      {"hidden", [&](TrainerConfig& c) { c.model.hidden = big; }},
      {"lambda_mim", [&](TrainerConfig& c) { c.model.lambda_mim = nan; }},
      {"discriminator_width", [&](TrainerConfig& c) { c.model.discriminator_width = big; }},
  };
  const TrainerConfig good = *ReferenceTrainerConfig("pp_easy", Method::kMixture);
  ASSERT_TRUE(ValidateTrainerConfig(good).ok());
  for (const Bad& b : bad) {
    TrainerConfig c = good;
    b.set(c);
    const Status st = ValidateTrainerConfig(c);
    EXPECT_FALSE(st.ok()) << b.field;
    EXPECT_EQ(st.message().rfind(b.field, 0), 0u) << "the error names the field: " << st.message();
  }
}

// The Table 1 protocol's demonstrations (docs/results.md): the reference's training files have 2
// fires at fc_medium and 3 fires with an 800-step cap at fc_hard; elsewhere the preset's env.
TEST(TrainerConfigDemoEnv, ReferenceTrainingFilesPerPreset) {
  for (const char* method : {"mixture", "ma_gail", "nc_ma_gail", "bc_dc", "marl"}) {
    const auto m = *ParseMethod(method);
    EXPECT_EQ(ReferenceTrainerConfig("fc_medium", m)->demo_n_fires, 2) << method;
    EXPECT_EQ(ReferenceTrainerConfig("fc_medium", m)->demo_max_steps, 0) << method;
    EXPECT_EQ(ReferenceTrainerConfig("fc_hard", m)->demo_n_fires, 3) << method;
    EXPECT_EQ(ReferenceTrainerConfig("fc_hard", m)->demo_max_steps, 800) << method;
    for (const char* preset : {"fc_easy", "pp_easy", "pp_medium", "pcp_hard"}) {
      EXPECT_EQ(ReferenceTrainerConfig(preset, m)->demo_n_fires, 0) << preset;
      EXPECT_EQ(ReferenceTrainerConfig(preset, m)->demo_max_steps, 0) << preset;
    }
  }
}

TEST(TrainerConfigDemoEnv, AnEnvThePresetRefusesNamesTheFields) {
  TrainerConfig c = *ReferenceTrainerConfig("pp_easy", Method::kMixture);
  c.demo_n_fires = 2;  // predator-prey has no fires
  Status st = ValidateTrainerConfig(c);
  ASSERT_FALSE(st.ok());
  EXPECT_EQ(st.message().rfind("demo_n_fires / demo_max_steps: ", 0), 0u) << st.message();
  EXPECT_NE(st.message().find("FireCommander"), std::string::npos) << st.message();
  c = *ReferenceTrainerConfig("fc_medium", Method::kMixture);
  c.demo_n_fires = 65;
  st = ValidateTrainerConfig(c);
  ASSERT_FALSE(st.ok());
  EXPECT_EQ(st.message().rfind("demo_n_fires", 0), 0u) << st.message();
  c.demo_n_fires = 60;  // 60 fires + 5 robots do not fit... 10x10 holds them: a legal, odd env
  EXPECT_TRUE(ValidateTrainerConfig(c).ok()) << ValidateTrainerConfig(c).ToString();
  c.demo_n_fires = 0;
  c.demo_max_steps = -1;
  st = ValidateTrainerConfig(c);
  ASSERT_FALSE(st.ok());
  EXPECT_EQ(st.message().rfind("demo_max_steps", 0), 0u) << st.message();
}

}  // namespace
}  // namespace mixture::core
