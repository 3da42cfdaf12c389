// Which modules one training iteration moves (spec §5.8, quirk Q2): with the default parameter
// groups every policy, critic and discriminator tensor changes after one combined iteration;
// with q2_untrained_comm_modules the PPO trainer leaves the reverse model bit-identical while
// the rest learns, and the combined trainer (one Adam over everything) ignores the flag.
#include <map>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "envs/demos/demo_gen.h"
#include "envs/demos/demo_io.h"
#include "core/env_spec.h"
#include "learner/learner.h"
#include "actor/rollout_worker.h"
#include "learner/threads.h"
#include "core/trainer_config.h"

namespace mixture::learner {
namespace {

using Values = std::vector<std::pair<std::string, std::vector<float>>>;

struct Snapshots {
  Values before, after;
  IterationMetrics metrics;
};

// A small MixTURE learner for `preset` on heuristic demos; one RunIteration on a fresh rollout.
Snapshots OneIteration(const std::string& preset, bool q2) {
  model::SetComputeThreads(1);
  auto spec = *core::MakeEnvSpec(preset);
  auto config = *core::ReferenceTrainerConfig(preset, core::Method::kMixture);
  config.rollout_steps = 256;
  config.num_envs = 4;
  config.model.hidden = 32;
  config.q2_untrained_comm_modules = q2;
  envs::Demonstrations demos;
  demos.header = envs::MakeDemoHeader(*spec, proto::DEMO_SOURCE_HEURISTIC, "heuristic", 1);
  demos.episodes = *envs::GenerateDemos(spec, 1500, 1);
  auto learner = Learner::Create(config, spec, &demos);
  EXPECT_TRUE(learner.ok()) << learner.status().ToString();
  actor::RolloutWorker worker(spec, config.model, config.num_envs, config.segment_length, 7);
  EXPECT_TRUE(worker.SetWeights((*learner)->PolicyWeights(), (*learner)->version()).ok());
  Snapshots s;
  s.before = (*learner)->NamedParameterValues();
  s.metrics = (*learner)->RunIteration(worker.Collect(config.rollout_steps));
  s.after = (*learner)->NamedParameterValues();
  return s;
}

bool Contains(const std::string& name, const char* part) {
  return name.find(part) != std::string::npos;
}

// name -> whether its values changed (bit-exact comparison).
std::map<std::string, bool> Changed(const Snapshots& s) {
  std::map<std::string, bool> out;
  EXPECT_EQ(s.before.size(), s.after.size());
  for (size_t i = 0; i < s.before.size() && i < s.after.size(); ++i) {
    EXPECT_EQ(s.before[i].first, s.after[i].first);
    out[s.before[i].first] = s.before[i].second != s.after[i].second;
  }
  return out;
}

void ExpectPrefixes(const std::map<std::string, bool>& changed, bool attention) {
  int policy = 0, critic = 0, discriminator = 0, mim = 0, comm = 0;
  for (const auto& [name, moved] : changed) {
    policy += name.rfind("policy.", 0) == 0;
    critic += name.rfind("critic.", 0) == 0;
    discriminator += name.rfind("discriminator.", 0) == 0;
    mim += Contains(name, "mim");
    comm += Contains(name, "comm_attention") || Contains(name, "comm_norm");
  }
  EXPECT_GT(policy, 0);
  EXPECT_GT(critic, 0);
  EXPECT_GT(discriminator, 0);
  EXPECT_GT(mim, 0);
  EXPECT_EQ(comm > 0, attention);
}

TEST(Optimisation, EveryTrainableModuleChangesAfterOneCombinedStep) {
  const Snapshots s = OneIteration("fc_medium", /*q2=*/false);
  EXPECT_GT(s.metrics.updates, 0);
  EXPECT_GT(s.metrics.bc_loss, 0.0);  // the BC term took part
  EXPECT_GT(s.metrics.mim_loss, 0.0);
  const auto changed = Changed(s);
  ExpectPrefixes(changed, /*attention=*/true);
  for (const auto& [name, moved] : changed) EXPECT_TRUE(moved) << name << " did not change";
}

TEST(Optimisation, Q2FreezesTheReverseModelUnderThePpoTrainerOnly) {
  // Easy MixTURE: the PPO trainer with the fully-connected head and the MLP reverse model.
  const Snapshots ppo = OneIteration("pp_easy", /*q2=*/true);
  EXPECT_GT(ppo.metrics.updates, 0);
  EXPECT_GT(ppo.metrics.mim_loss, 0.0);  // the loss exists, its parameters are not stepped
  const auto frozen = Changed(ppo);
  ExpectPrefixes(frozen, /*attention=*/false);
  for (const auto& [name, moved] : frozen) {
    if (Contains(name, "mim")) {
      EXPECT_FALSE(moved) << name << " changed although Q2 leaves it untrained";
    } else {
      EXPECT_TRUE(moved) << name << " did not change";
    }
  }
  // Without the quirk the same trainer also steps the reverse model.
  for (const auto& [name, moved] : Changed(OneIteration("pp_easy", /*q2=*/false))) {
    EXPECT_TRUE(moved) << name << " did not change (q2 off)";
  }
  // The combined trainer optimises everything whatever the flag says.
  const auto combined = Changed(OneIteration("fc_medium", /*q2=*/true));
  ExpectPrefixes(combined, /*attention=*/true);
  for (const auto& [name, moved] : combined) {
    EXPECT_TRUE(moved) << name << " did not change under the combined trainer";
  }
}

}  // namespace
}  // namespace mixture::learner
