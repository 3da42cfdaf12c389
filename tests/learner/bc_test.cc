// Offline behavioural cloning (BC+DC, spec §7.2, §8.3) learns the heuristic: after a few BC
// epochs on pp_easy heuristic demonstrations the policy's greedy action matches the demo action
// far more often than chance (1/5 for the five PP actions) and than before training.
#include <chrono>
#include <cstdio>

#include <gtest/gtest.h>

#include "envs/demos/demo_gen.h"
#include "envs/demos/demo_io.h"
#include "core/env_spec.h"
#include "learner/learner.h"
#include "learner/threads.h"
#include "core/trainer_config.h"

namespace mixture::learner {
namespace {

TEST(BehaviouralCloning, HeuristicDemosReachClearlyHigherAccuracyThanChance) {
  model::SetComputeThreads(1);
  const auto start = std::chrono::steady_clock::now();
  auto spec = *core::MakeEnvSpec("pp_easy");
  for (int i = 0; i < spec->num_agents(); ++i) ASSERT_EQ(spec->num_actions(i), 5);
  const double chance = 1.0 / 5;
  auto config = *core::ReferenceTrainerConfig("pp_easy", core::Method::kBcDc);
  envs::Demonstrations demos;
  demos.header = envs::MakeDemoHeader(*spec, proto::DEMO_SOURCE_HEURISTIC, "heuristic", 2);
  demos.episodes = *envs::GenerateDemos(spec, 3000, 2);
  auto created = Learner::Create(config, spec, &demos);
  ASSERT_TRUE(created.ok()) << created.status().ToString();
  Learner& learner = **created;

  const double initial = learner.DemoActionAccuracy();
  constexpr int kEpochs = 12;
  double first_loss = 0, last_loss = 0;
  for (int epoch = 0; epoch < kEpochs; ++epoch) {
    const IterationMetrics m = learner.RunBcEpoch();
    ASSERT_GT(m.updates, 0);
    if (epoch == 0) first_loss = m.bc_loss;
    last_loss = m.bc_loss;
  }
  const double trained = learner.DemoActionAccuracy();
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("BC+DC pp_easy: greedy demo-action accuracy %.4f untrained, %.4f after %d epochs "
              "(BC loss %.4f -> %.4f, %.1f s)\n",
              initial, trained, kEpochs, first_loss, last_loss, seconds);
  EXPECT_LT(last_loss, first_loss);
  EXPECT_NEAR(initial, chance, 0.1);  // near-uniform initial policy (head shrink)
  // Measured 0.7713 here (0.77-0.79 over six config / demo seeds; 0.85 after 30 epochs): the
  // bound 0.5 is about half-way between chance (0.2) and the measured accuracy.
  EXPECT_GT(trained, 0.5);
  EXPECT_GT(trained, initial + 0.25);
}

}  // namespace
}  // namespace mixture::learner
