// Whole training iterations through the two update backends: a learner with the fused backend
// and one with the autograd backend start from the same state (same seed: same initial weights
// and streams), train on the same rollouts for two iterations, and must agree to float rounding
// on every loss, on every parameter after the updates (compared with how far the updates moved
// them), and on the next rollout's log-probabilities.
#include <algorithm>
#include <cmath>
#include <optional>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "actor/rollout_worker.h"
#include "core/env_spec.h"
#include "core/trainer_config.h"
#include "envs/demos/demo_gen.h"
#include "envs/demos/demo_io.h"
#include "envs/heuristics/kmeans.h"
#include "learner/fused_ppo.h"
#include "learner/learner.h"
#include "model/compute_threads.h"

namespace mixture::learner {
namespace {

using Values = std::vector<std::pair<std::string, std::vector<float>>>;

// The policy's architecture when it is not the method's reference one (TrainConfig comm,
// comm_heads, comm_layer_norm, reverse_model, reverse_heads).
struct Architecture {
  core::CommKind comm;
  core::MimKind reverse;
  int heads = 2;  // of the communication and of the reverse attention
  bool layer_norm = true;
};

struct Case {
  std::string preset;
  core::Method method;
  int hidden;
  std::optional<Architecture> architecture = std::nullopt;
  bool readme = false;  // the README configuration's trainer (configs/readme_*.pbtxt)
};

std::string Describe(const Case& c) {
  std::string what = c.preset + " " + core::MethodName(c.method) + " hidden " + std::to_string(c.hidden);
  if (c.architecture) {
    const Architecture& a = *c.architecture;
    what += std::string(" comm ") + core::CommKindName(a.comm) + " reverse " + core::MimKindName(a.reverse) +
            " heads " + std::to_string(a.heads) + (a.layer_norm ? "" : " no LayerNorm");
  }
  return what + (c.readme ? " (README trainer)" : "");
}

void Apply(const Case& c, core::TrainerConfig* config) {
  if (c.architecture) {
    const Architecture& a = *c.architecture;
    core::ModelConfig& m = config->model;
    m.comm = a.comm;
    m.mim = a.reverse;
    m.comm_heads = m.reverse_heads = a.heads;
    m.comm_layer_norm = a.layer_norm;
    if (a.reverse == core::MimKind::kNone) m.lambda_mim = 0;
    if (a.reverse != core::MimKind::kNone && m.lambda_mim == 0) m.lambda_mim = 0.1;
  }
  if (c.readme) {
    config->model.lambda_mim = 0.01;
    config->combined = true;
    config->bc_weight = 0.1;
    config->lr = 1e-3;
    config->grad_clip = 0;
  }
}

core::TrainerConfig SmallConfig(const Case& c, bool fused) {
  core::TrainerConfig config = *core::ReferenceTrainerConfig(c.preset, c.method);
  Apply(c, &config);
  config.rollout_steps = 256;
  config.num_envs = 4;
  config.model.hidden = c.hidden;
  config.minibatch_segments = std::min(config.minibatch_segments, 8);
  config.fused_update = fused;
  config.model.fused_sampling = true;  // the same rollouts for both (the actors' sampler)
  return config;
}

double MaxAbsDiff(const Values& a, const Values& b, double* max_moved, const Values* start) {
  double worst = 0;
  EXPECT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size() && i < b.size(); ++i) {
    EXPECT_EQ(a[i].first, b[i].first);
    for (size_t j = 0; j < a[i].second.size(); ++j) {
      worst = std::max(worst, static_cast<double>(std::fabs(a[i].second[j] - b[i].second[j])));
      if (start) *max_moved = std::max(*max_moved, static_cast<double>(std::fabs(a[i].second[j] - (*start)[i].second[j])));
    }
  }
  return worst;
}

void ExpectClose(double a, double b, const std::string& what) {
  EXPECT_NEAR(a, b, 1e-4 + 2e-3 * std::fabs(b)) << what;
}

void RunCase(const Case& c) {
  SCOPED_TRACE(Describe(c));
  model::SetComputeThreads(1);
  auto spec = *core::MakeEnvSpec(c.preset);
  const core::TrainerConfig fused_config = SmallConfig(c, true), autograd_config = SmallConfig(c, false);
  ASSERT_TRUE(core::ValidateTrainerConfig(fused_config).ok()) << core::ValidateTrainerConfig(fused_config).ToString();
  ASSERT_TRUE(FusedPpo::Supports(fused_config));
  ASSERT_FALSE(FusedPpo::Supports(autograd_config));
  envs::Demonstrations demos;
  const int comm = fused_config.model.comm_size;  // MA-GAIL, MARL: the discrete-message wrapper
  demos.header = envs::MakeDemoHeader(*spec, proto::DEMO_SOURCE_HEURISTIC, "heuristic", 1, comm);
  demos.episodes = *envs::GenerateDemos(spec, 2000, 1);
  if (comm > 0) ASSERT_TRUE(envs::AddHeuristicComm(*spec, &demos.episodes, 1).ok());
  const envs::Demonstrations* used = core::NeedsDemos(fused_config) ? &demos : nullptr;
  auto fused = Learner::Create(fused_config, spec, used);
  auto autograd = Learner::Create(autograd_config, spec, used);
  ASSERT_TRUE(fused.ok()) << fused.status().ToString();
  ASSERT_TRUE(autograd.ok()) << autograd.status().ToString();
  const Values start = (*fused)->NamedParameterValues();
  double moved = 0;
  ASSERT_EQ(MaxAbsDiff(start, (*autograd)->NamedParameterValues(), &moved, nullptr), 0.0);
  actor::RolloutWorker worker(spec, fused_config.model, fused_config.num_envs, fused_config.segment_length, 7);
  for (int iteration = 0; iteration < 2; ++iteration) {
    ASSERT_TRUE(worker.SetWeights((*fused)->PolicyWeights(), (*fused)->version()).ok());
    const std::vector<core::TrajectoryChunk> chunks = worker.Collect(fused_config.rollout_steps);
    const IterationMetrics a = (*fused)->RunIteration(chunks), b = (*autograd)->RunIteration(chunks);
    const std::string it = " (iteration " + std::to_string(iteration + 1) + ")";
    EXPECT_EQ(a.updates, b.updates) << it;
    EXPECT_GT(a.updates, 0) << it;
    ExpectClose(a.policy_loss, b.policy_loss, "policy loss" + it);
    ExpectClose(a.value_loss, b.value_loss, "value loss" + it);
    ExpectClose(a.mim_loss, b.mim_loss, "MIM loss" + it);
    ExpectClose(a.bc_loss, b.bc_loss, "BC loss" + it);
    ExpectClose(a.discriminator_loss, b.discriminator_loss, "discriminator loss" + it);
    ExpectClose(a.mean_reward, b.mean_reward, "mean reward" + it);
  }
  // Parameters: the two backends' difference is rounding, far below what training moved them.
  const double diff = MaxAbsDiff((*fused)->NamedParameterValues(), (*autograd)->NamedParameterValues(), &moved, &start);
  EXPECT_GT(moved, 1e-3);
  EXPECT_LT(diff, 0.05 * moved) << "largest parameter difference " << diff << ", largest move " << moved;
  // The next rollout from each learner's weights: same seed, so the same draws; the behaviour
  // log-probabilities agree wherever the sampled actions do (nearly everywhere).
  actor::RolloutWorker wa(spec, fused_config.model, 4, fused_config.segment_length, 11);
  actor::RolloutWorker wb(spec, fused_config.model, 4, fused_config.segment_length, 11);
  ASSERT_TRUE(wa.SetWeights((*fused)->PolicyWeights(), 2).ok());
  ASSERT_TRUE(wb.SetWeights((*autograd)->PolicyWeights(), 2).ok());
  const auto ca = wa.Collect(128), cb = wb.Collect(128);
  ASSERT_EQ(ca.size(), cb.size());
  int64_t compared = 0, same_actions = 0;
  double worst = 0;
  for (size_t e = 0; e < ca.size(); ++e) {
    const size_t steps = std::min(ca[e].actions.size(), cb[e].actions.size());
    for (size_t j = 0; j < steps; ++j) {
      ++compared;
      if (ca[e].actions[j] != cb[e].actions[j]) break;  // the episodes diverge from here on
      ++same_actions;
      worst = std::max(worst, static_cast<double>(std::fabs(ca[e].log_probs[j] - cb[e].log_probs[j])));
    }
  }
  EXPECT_GT(same_actions, compared * 9 / 10);
  EXPECT_LT(worst, 1e-3) << "largest log-probability difference";
}

// BC+DC: two epochs of offline BC (minibatches of bc_offline_minibatch segments, the hidden
// state carried between a trajectory's segments) through each backend from the same start.
void RunBcDcCase(const std::string& preset, int hidden, int update_threads) {
  SCOPED_TRACE(preset + " bc_dc hidden " + std::to_string(hidden) + " update threads " + std::to_string(update_threads));
  model::SetComputeThreads(1);
  auto spec = *core::MakeEnvSpec(preset);
  core::TrainerConfig fused_config = *core::ReferenceTrainerConfig(preset, core::Method::kBcDc);
  fused_config.model.hidden = hidden;
  fused_config.update_threads = update_threads;
  core::TrainerConfig autograd_config = fused_config;
  autograd_config.fused_update = false;
  ASSERT_TRUE(FusedPpo::Supports(fused_config));
  ASSERT_FALSE(FusedPpo::Supports(autograd_config));
  envs::Demonstrations demos;
  demos.header = envs::MakeDemoHeader(*spec, proto::DEMO_SOURCE_HEURISTIC, "heuristic", 1, 0);
  demos.episodes = *envs::GenerateDemos(spec, 1500, 1);
  auto fused = Learner::Create(fused_config, spec, &demos);
  auto autograd = Learner::Create(autograd_config, spec, &demos);
  ASSERT_TRUE(fused.ok()) << fused.status().ToString();
  ASSERT_TRUE(autograd.ok()) << autograd.status().ToString();
  const Values start = (*fused)->NamedParameterValues();
  double moved = 0;
  ASSERT_EQ(MaxAbsDiff(start, (*autograd)->NamedParameterValues(), &moved, nullptr), 0.0);
  for (int epoch = 0; epoch < 2; ++epoch) {
    const IterationMetrics a = (*fused)->RunBcEpoch(), b = (*autograd)->RunBcEpoch();
    const std::string it = " (epoch " + std::to_string(epoch + 1) + ")";
    EXPECT_EQ(a.updates, b.updates) << it;
    EXPECT_GT(a.updates, 10) << it;
    ExpectClose(a.bc_loss, b.bc_loss, "BC loss" + it);
  }
  EXPECT_EQ((*fused)->version(), 2);
  const double diff = MaxAbsDiff((*fused)->NamedParameterValues(), (*autograd)->NamedParameterValues(), &moved, &start);
  EXPECT_GT(moved, 1e-3);
  // Rounding leaves ~3e-4 of the move (2e-5 of 0.06-0.08); a BC weight of 0.9 instead of 1
  // (nearly undone by Adam's scaling) leaves 0.06.
  EXPECT_LT(diff, 0.005 * moved) << "largest parameter difference " << diff << ", largest move " << moved;
}

// The reference BC+DC model (attention communication, trained: Q2 fixed) at easy and medium,
// with one and two update threads.
TEST(BackendEquivalence, BcDcEpochs) {
  RunBcDcCase("pp_easy", 32, 1);
  RunBcDcCase("fc_easy", 32, 2);
  RunBcDcCase("pcp_medium", 48, 2);
}

TEST(BackendEquivalence, PpEasyMixtureAttentionAndMim) { RunCase({"pp_easy", core::Method::kMixture, 32}); }
TEST(BackendEquivalence, FcEasyMixture) { RunCase({"fc_easy", core::Method::kMixture, 32}); }
TEST(BackendEquivalence, PcpEasyMaGail) { RunCase({"pcp_easy", core::Method::kMaGail, 32}); }
TEST(BackendEquivalence, PpEasyMarl) { RunCase({"pp_easy", core::Method::kMarl, 32}); }
// The combined BC + PPO trainer of medium / hard (one Adam, BC term, no clip).
TEST(BackendEquivalence, PpMediumMixtureCombinedBc) { RunCase({"pp_medium", core::Method::kMixture, 32}); }

// Architecture by config: every communication x reverse model the reference's agent classes
// define (RecurrentAgents, RecurrentCommChannelAgents, RecurrentAttentionCommAgents,
// RecurrentMIMAgents2, MLPAttentionMIMAgents, FullAttentionMIMAgents), on methods and sizes
// whose reference model is another one.
TEST(BackendEquivalence, EveryReferenceCommAndReverseModel) {
  using core::CommKind;
  using core::MimKind;
  const std::vector<std::pair<CommKind, MimKind>> allowed = {
      {CommKind::kNone, MimKind::kNone},           {CommKind::kFullyConnected, MimKind::kNone},
      {CommKind::kAttention, MimKind::kNone},      {CommKind::kFullyConnected, MimKind::kMlp},
      {CommKind::kAttention, MimKind::kMlp},       {CommKind::kAttention, MimKind::kAttention}};
  for (const auto& [comm, reverse] : allowed) {
    RunCase({"pcp_easy", core::Method::kMixture, 32, Architecture{comm, reverse}});
  }
  // With the discrete-message wrapper (MA-GAIL): logits hold the message logits too.
  RunCase({"pp_easy", core::Method::kMaGail, 32, Architecture{CommKind::kAttention, MimKind::kAttention}});
  RunCase({"fc_easy", core::Method::kMarl, 32, Architecture{CommKind::kFullyConnected, MimKind::kMlp}});
}

// 1, 2 and 4 heads (H = 32 divisible by each), with and without the LayerNorm, for the
// attention communication alone and with the attention reverse model.
TEST(BackendEquivalence, AttentionHeadsAndLayerNorm) {
  for (int heads : {1, 2, 4}) {
    for (bool layer_norm : {true, false}) {
      RunCase({"pp_easy", core::Method::kMixture, 32,
               Architecture{core::CommKind::kAttention, core::MimKind::kAttention, heads, layer_norm}});
    }
  }
  RunCase({"fc_easy", core::Method::kNcMaGail, 32, Architecture{core::CommKind::kAttention, core::MimKind::kNone, 4, false}});
}

// The README configuration (configs/readme_*.pbtxt): attention + attention reverse model with
// the combined BC + PPO trainer at easy, and at medium with 1 fire.
TEST(BackendEquivalence, ReadmeConfiguration) {
  const Architecture full_attention{core::CommKind::kAttention, core::MimKind::kAttention};
  RunCase({"pp_easy", core::Method::kMixture, 32, full_attention, /*readme=*/true});
  RunCase({"fc_medium", core::Method::kMixture, 32, full_attention, /*readme=*/true});
}

}  // namespace
}  // namespace mixture::learner
