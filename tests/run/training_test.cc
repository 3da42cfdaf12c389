// A short real training run: MixTURE on pp_easy for 40 iterations (about a minute on one core)
// must beat the uniform-random policy's steps-to-win by a clear margin, and its run directory
// must hold everything the trainer promises.
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <unistd.h>

#include "core/env_spec.h"
#include "envs/demos/demo_io.h"
#include "envs/heuristics/policy_stats.h"
#include "learner/threads.h"
#include "run/trainer.h"

namespace mixture::learner {
namespace {

TEST(Training, ShortPpEasyMixtureRunBeatsRandom) {
  model::SetComputeThreads(1);
  const std::string dir = (std::filesystem::temp_directory_path() /
                           ("mixture_training_" + std::to_string(getpid()))).string();
  std::filesystem::remove_all(dir);
  run::TrainOptions options;
  options.config = *core::ReferenceTrainerConfig("pp_easy", core::Method::kMixture);
  options.config.iterations = 40;
  options.config.final_repeats = 3;
  options.out_dir = dir;
  options.progress = false;
  auto summary = run::Train(options);
  ASSERT_TRUE(summary.ok()) << summary.status().ToString();

  auto spec = *core::MakeEnvSpec("pp_easy");
  const auto random = envs::RunReferencePolicy(spec, envs::ReferencePolicy::kRandom, 1000, 1);
  const double random_mean = envs::Summarize(random.lengths).mean;  // ~19.9 of a cap of 20
  EXPECT_LT(summary->steps_to_win_mean, random_mean - 2.0)
      << "trained " << summary->steps_to_win_mean << " vs random " << random_mean;
  EXPECT_GT(summary->win_rate, random.won_fraction + 0.2);
  EXPECT_LT(summary->best_eval, summary->initial_eval);

  for (const char* f : {"config.pbtxt", "metrics.csv", "summary.json", "best/weights.bin",
                        "best/manifest.pbtxt", "state/manifest.pbtxt", "state/policy.pt"}) {
    EXPECT_TRUE(std::filesystem::exists(dir + "/" + f)) << f;
  }
  std::ifstream csv(dir + "/metrics.csv");
  int rows = 0;
  for (std::string line; std::getline(csv, line);) ++rows;
  EXPECT_EQ(rows, 1 + 1 + 40);  // header, untrained evaluation, 40 iterations
  std::ifstream in(dir + "/summary.json");
  std::stringstream json;
  json << in.rdbuf();
  for (const char* key : {"preset", "method", "seed", "iterations", "env_steps", "wall_seconds",
                          "steps_to_win_mean", "steps_to_win_std", "win_rate"}) {
    EXPECT_NE(json.str().find(std::string("\"") + key + "\""), std::string::npos) << key;
  }
  std::filesystem::remove_all(dir);
}

TEST(Training, ResumeContinuesExactlyWhereItStopped) {
  model::SetComputeThreads(1);
  const std::string base = (std::filesystem::temp_directory_path() /
                            ("mixture_resume_" + std::to_string(getpid()))).string();
  std::filesystem::remove_all(base);
  run::TrainOptions options;
  options.config = *core::ReferenceTrainerConfig("pcp_easy", core::Method::kMaGail);
  options.config.iterations = 4;
  options.config.rollout_steps = 512;
  options.config.eval_every = 2;
  options.config.eval_episodes = 10;
  options.config.final_repeats = 2;
  options.config.demo_steps = 500;
  options.progress = false;
  options.out_dir = base + "/straight";
  auto straight = run::Train(options);
  ASSERT_TRUE(straight.ok()) << straight.status().ToString();

  options.out_dir = base + "/split";
  options.stop_after = 3;  // stops between evaluations: state saved at iteration 3
  ASSERT_TRUE(run::Train(options).ok());
  options.resume = true;
  options.stop_after = 0;
  auto resumed = run::Train(options);
  ASSERT_TRUE(resumed.ok()) << resumed.status().ToString();
  EXPECT_EQ(resumed->env_steps, straight->env_steps);
  EXPECT_EQ(resumed->steps_to_win_mean, straight->steps_to_win_mean);
  EXPECT_EQ(resumed->best_eval, straight->best_eval);
  auto read = [](const std::string& p) {
    std::ifstream in(p, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  };
  EXPECT_EQ(read(base + "/straight/best/weights.bin"), read(base + "/split/best/weights.bin"));
  std::filesystem::remove_all(base);
}

// The Table 1 protocol's FC demonstrations (docs/results.md): `train` at fc_medium generates the
// reference's 2-fire training file and at fc_hard 3 fires with an 800-step cap, while the run's
// own env (evaluation) stays the preset's; a demo_file given in the config is used as it is.
TEST(Training, GeneratedFcDemonstrationsFollowTheReferenceTrainingFiles) {
  const std::string base = (std::filesystem::temp_directory_path() /
                            ("mixture_demo_env_" + std::to_string(getpid()))).string();
  std::filesystem::remove_all(base);
  struct Case { const char* preset; int fires, cap; };
  for (const Case& k : {Case{"fc_easy", 1, 80}, Case{"fc_medium", 2, 80}, Case{"fc_hard", 3, 800}}) {
    core::TrainerConfig c = *core::ReferenceTrainerConfig(k.preset, core::Method::kMixture);
    c.demo_steps = 300;
    const std::string dir = base + "/" + k.preset;
    std::filesystem::create_directories(dir);
    auto spec = *core::MakeEnvSpec(k.preset);
    auto path = run::PrepareDemoFile(c, spec, dir);
    ASSERT_TRUE(path.ok()) << path.status().ToString();
    auto demos = envs::ReadDemoFile(*path);
    ASSERT_TRUE(demos.ok()) << demos.status().ToString();
    EXPECT_EQ(demos->header.n_fires(), k.fires) << k.preset;
    EXPECT_EQ(demos->header.max_steps(), k.cap) << k.preset;
    EXPECT_EQ(spec->n_fires, 1) << "the run's own env keeps the preset's fires";
    int64_t steps = 0;
    for (const auto& e : demos->episodes) steps += e.length();
    EXPECT_GE(steps, 300);
  }
  std::filesystem::remove_all(base);
}

}  // namespace
}  // namespace mixture::learner
