// Architecture by config in whole runs: each README configuration (configs/readme_*.pbtxt)
// loads with the settings it documents and trains for two iterations through the combined BC +
// PPO trainer; and a run with a non-reference architecture (4-head attention without
// LayerNorm, a 1-head attention reverse model) is rebuilt from what its manifests record, by
// --resume and by `eval --checkpoint`'s path (CheckpointTrainerConfig + Evaluator).
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "actor/evaluator.h"
#include "checkpoint.pb.h"
#include "common/text_proto.h"
#include "core/env_spec.h"
#include "core/policy_layout.h"
#include "core/trainer_config.h"
#include "model/compute_threads.h"
#include "model/weights_file.h"
#include "run/trainer.h"

namespace mixture {
namespace {

namespace fs = std::filesystem;

std::string TempDir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("mixture_arch_" + name + "_" + std::to_string(getpid()));
  fs::remove_all(dir);
  return dir.string();
}

// The project's configs/ (this file is tests/run/architecture_run_test.cc).
std::string ConfigPath(const std::string& name) {
  return (fs::path(__FILE__).parent_path().parent_path().parent_path() / "configs" / name).string();
}

// Column `name` of every iteration row (not the untrained evaluation's) of RUN/metrics.csv.
std::vector<double> Column(const std::string& run, const std::string& name) {
  std::ifstream in(run + "/metrics.csv");
  std::string line;
  std::getline(in, line);
  std::vector<std::string> header;
  std::stringstream hs(line);
  for (std::string cell; std::getline(hs, cell, ',');) header.push_back(cell);
  const size_t col = std::find(header.begin(), header.end(), name) - header.begin();
  EXPECT_LT(col, header.size()) << name;
  std::vector<double> out;
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    std::stringstream ls(line);
    for (std::string cell; std::getline(ls, cell, ',');) cells.push_back(cell);
    if (cells.size() > col && cells[0] != "0" && !cells[col].empty()) out.push_back(std::stod(cells[col]));
  }
  return out;
}

TEST(ArchitectureRun, ReadmeConfigsLoadAndTrain) {
  model::SetComputeThreads(1);
  for (const char* preset : {"pp_easy", "pcp_easy", "fc_easy", "fc_medium"}) {
    const std::string file = ConfigPath(std::string("readme_") + preset + ".pbtxt");
    SCOPED_TRACE(file);
    auto config = run::LoadRunConfig(file);
    ASSERT_TRUE(config.ok()) << config.status().ToString();
    const core::TrainerConfig& c = *config;
    EXPECT_EQ(c.preset, preset);
    EXPECT_EQ(c.method, core::Method::kMixture);
    EXPECT_EQ(c.model.comm, core::CommKind::kAttention);
    EXPECT_EQ(c.model.mim, core::MimKind::kAttention);
    EXPECT_EQ(c.model.comm_heads, 2);
    EXPECT_TRUE(c.model.comm_layer_norm);
    EXPECT_EQ(c.model.hidden, 64);
    EXPECT_DOUBLE_EQ(c.model.lambda_mim, 0.01);
    EXPECT_TRUE(c.combined);
    EXPECT_DOUBLE_EQ(c.bc_weight, 0.1);
    EXPECT_EQ(c.minibatch_segments, 32);
    EXPECT_EQ(c.bc_minibatch, 32);
    EXPECT_DOUBLE_EQ(c.lr, 1e-3);
    EXPECT_EQ(c.grad_clip, 0.0);
    EXPECT_EQ(c.model.discriminator, core::DiscriminatorKind::kMixed);
    if (std::string(preset) == "fc_medium") {
      EXPECT_EQ((*core::MakeEnvSpec(preset))->n_fires, 1);
    }

    run::TrainOptions options;
    options.config = c;
    options.config.iterations = 2;
    options.config.rollout_steps = 1024;
    options.config.num_envs = 4;
    options.config.eval_every = 2;
    options.config.eval_episodes = 4;
    options.config.final_repeats = 1;
    options.config.demo_steps = 3000;  // > 32 demonstration episodes for the BC minibatch
    options.out_dir = TempDir(preset);
    options.progress = false;
    auto summary = run::Train(options);
    ASSERT_TRUE(summary.ok()) << summary.status().ToString();
    EXPECT_EQ(summary->iterations, 2);
    EXPECT_GT(summary->steps_to_win_mean, 0);
    // The combined trainer ran: a BC term and a MIM term in both iterations.
    const std::vector<double> bc = Column(options.out_dir, "bc_loss"), mim = Column(options.out_dir, "mim_loss");
    ASSERT_EQ(bc.size(), 2u);
    ASSERT_EQ(mim.size(), 2u);
    for (double v : bc) EXPECT_GT(v, 0);
    for (double v : mim) EXPECT_GT(v, 0);
    fs::remove_all(options.out_dir);
  }
}

// The fast configuration (configs/fast_*_easy.pbtxt): the README configuration with half the
// rollout, twice the lr and ten times the BC weight. Each file loads as the README file of its
// preset but for those three fields; pp_easy's, in process, gets from the random policy's 19.9
// steps to under 13 within 20 iterations (its 3 seeds over DDS reached <= 11.16 at iterations
// 10-30, docs/benchmarks.md "Main job").
TEST(ArchitectureRun, FastConfigsDifferFromTheReadmeOnesInThreeFieldsAndLearnQuickly) {
  model::SetComputeThreads(1);
  for (const char* preset : {"pp_easy", "pcp_easy", "fc_easy"}) {
    SCOPED_TRACE(preset);
    auto fast = run::LoadRunConfig(ConfigPath(std::string("fast_") + preset + ".pbtxt"));
    auto readme = run::LoadRunConfig(ConfigPath(std::string("readme_") + preset + ".pbtxt"));
    ASSERT_TRUE(fast.ok()) << fast.status().ToString();
    ASSERT_TRUE(readme.ok()) << readme.status().ToString();
    EXPECT_EQ(fast->rollout_steps, 2048);
    EXPECT_DOUBLE_EQ(fast->lr, 2e-3);
    EXPECT_DOUBLE_EQ(fast->bc_weight, 1.0);
    core::TrainerConfig same = *fast;
    same.rollout_steps = readme->rollout_steps;
    same.lr = readme->lr;
    same.critic_lr = readme->critic_lr;
    same.bc_weight = readme->bc_weight;
    same.iterations = readme->iterations;
    proto::TrainConfig a, b;
    core::ToProto(same, &a);
    core::ToProto(*readme, &b);
    EXPECT_EQ(a.DebugString(), b.DebugString());
  }
  run::TrainOptions options;
  options.config = *run::LoadRunConfig(ConfigPath("fast_pp_easy.pbtxt"));
  options.config.iterations = 20;
  options.config.eval_every = 20;
  options.config.final_repeats = 1;
  options.out_dir = TempDir("fast");
  options.progress = false;
  auto summary = run::Train(options);
  ASSERT_TRUE(summary.ok()) << summary.status().ToString();
  EXPECT_LT(summary->best_eval, 13.0) << "random policy: 19.9 steps";
  EXPECT_LT(summary->steps_to_win_mean, 13.0);
  fs::remove_all(options.out_dir);
}

core::TrainerConfig UnusualArchitecture() {
  core::TrainerConfig c = *core::ReferenceTrainerConfig("pp_easy", core::Method::kMixture);
  c.model.comm = core::CommKind::kAttention;
  c.model.comm_heads = 4;
  c.model.comm_layer_norm = false;
  c.model.mim = core::MimKind::kAttention;
  c.model.reverse_heads = 1;
  c.model.hidden = 16;
  c.iterations = 2;
  c.rollout_steps = 256;
  c.num_envs = 2;
  c.eval_every = 1;
  c.eval_episodes = 2;
  c.final_repeats = 1;
  c.demo_steps = 1000;
  return c;
}

TEST(ArchitectureRun, ResumeAndEvalCheckpointRebuildTheConfiguredArchitecture) {
  model::SetComputeThreads(1);
  run::TrainOptions options;
  options.config = UnusualArchitecture();
  options.out_dir = TempDir("resume");
  options.progress = false;
  options.stop_after = 1;
  ASSERT_TRUE(run::Train(options).ok());
  // --resume reads the architecture from state/manifest.pbtxt (options.config is ignored).
  options.resume = true;
  options.stop_after = 0;
  options.config = core::TrainerConfig();
  auto resumed = run::Train(options);
  ASSERT_TRUE(resumed.ok()) << resumed.status().ToString();
  EXPECT_EQ(resumed->iterations, 2);

  const core::ModelConfig want = UnusualArchitecture().model;
  for (const char* manifest : {"state/manifest.pbtxt", "best/manifest.pbtxt"}) {
    SCOPED_TRACE(manifest);
    proto::CheckpointManifest m;
    ASSERT_TRUE(LoadTextProto(options.out_dir + "/" + manifest, &m).ok());
    auto c = core::CheckpointTrainerConfig(m.config(), manifest);
    ASSERT_TRUE(c.ok()) << c.status().ToString();
    EXPECT_EQ(c->model.comm, want.comm);
    EXPECT_EQ(c->model.comm_heads, 4);
    EXPECT_FALSE(c->model.comm_layer_norm);
    EXPECT_EQ(c->model.mim, want.mim);
    EXPECT_EQ(c->model.reverse_heads, 1);
    EXPECT_EQ(c->model.hidden, 16);
  }
  // eval --checkpoint: the recorded model takes the weights; the method's default one (with
  // its LayerNorm) is refused.
  proto::CheckpointManifest best;
  ASSERT_TRUE(LoadTextProto(options.out_dir + "/best/manifest.pbtxt", &best).ok());
  const core::TrainerConfig recorded = *core::CheckpointTrainerConfig(best.config(), "best");
  auto spec = *core::MakeEnvSpec("pp_easy");
  auto weights = model::ReadWeightsFile(options.out_dir + "/best/weights.bin");
  ASSERT_TRUE(weights.ok()) << weights.status().ToString();
  EXPECT_EQ(static_cast<int64_t>(weights->values.size()), core::PolicyLayout(*spec, recorded.model).num_values);
  actor::Evaluator evaluator(spec, recorded.model);
  EXPECT_TRUE(evaluator.SetWeights(*weights).ok());
  EXPECT_GT(evaluator.Run(4, 1).mean_length, 0);
  core::ModelConfig with_norm = recorded.model;
  with_norm.comm_layer_norm = true;
  actor::Evaluator other(spec, with_norm);
  EXPECT_FALSE(other.SetWeights(*weights).ok());
  fs::remove_all(options.out_dir);
}

}  // namespace
}  // namespace mixture
