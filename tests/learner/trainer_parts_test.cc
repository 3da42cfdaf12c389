// Transport-agnostic trainer pieces: segmenting (§13.2 golden), the rollout worker's chunks,
// the BC schedule, weight files, learner checkpoints and the Q5 / Q6 config fields.
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <numeric>
#include <set>

#include <gtest/gtest.h>
#include <unistd.h>

#include "learner/metrics_csv.h"
#include "common/file_util.h"
#include "config.pb.h"
#include "envs/demos/demo_gen.h"
#include "envs/demos/demo_io.h"
#include "core/env_spec.h"
#include "learner/bc_sampler.h"
#include "learner/learner.h"
#include "actor/rollout_worker.h"
#include "run/trainer.h"
#include "core/trainer_config.h"
#include "core/trajectory.h"
#include "model/weights_file.h"

namespace mixture::learner {
namespace {

std::string TempDir(const std::string& name) {
  auto dir = std::filesystem::temp_directory_path() /
             ("mixture_trainer_" + std::to_string(getpid()) + "_" + name);
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir.string();
}

TEST(Segments, TwentyStepEpisodeGivesEightEightFour) {
  std::vector<uint8_t> terminals(20, 0);
  terminals[19] = 1;
  EXPECT_EQ(core::SegmentStarts(terminals, 8), (std::vector<int32_t>{0, 8, 16}));
  // Two episodes (3 then 10 steps): segments never cross an episode start.
  std::vector<uint8_t> two(13, 0);
  two[2] = two[12] = 1;
  EXPECT_EQ(core::SegmentStarts(two, 8), (std::vector<int32_t>{0, 3, 11}));
}

TEST(RolloutWorker, ChunksHoldWholeEpisodesAndZeroHiddenAtEpisodeStarts) {
  auto spec = *core::MakeEnvSpec("pcp_easy");
  core::ModelConfig model = core::ReferenceModelConfig(core::Method::kMixture, true);
  actor::RolloutWorker worker(spec, model, 4, 8, 3);
  const auto chunks = worker.Collect(400);
  ASSERT_EQ(chunks.size(), 4u);
  const int n = spec->num_agents(), h = model.hidden;
  int64_t total = 0;
  for (const auto& c : chunks) {
    EXPECT_GE(c.length, 100);
    total += c.length;
    ASSERT_EQ(c.terminals.back(), 1);  // ends on an episode end
    EXPECT_EQ(std::accumulate(c.episode_lengths.begin(), c.episode_lengths.end(), 0), c.length);
    EXPECT_EQ(c.obs.size(), static_cast<size_t>(c.length) * spec->team_obs_size(0));
    EXPECT_EQ(c.log_probs.size(), static_cast<size_t>(c.length) * n);
    std::vector<uint8_t> terminals(c.terminals.begin(), c.terminals.end());
    EXPECT_EQ(c.segment_starts, core::SegmentStarts(terminals, 8));
    ASSERT_EQ(c.segment_hidden.size(), c.segment_starts.size() * n * h);
    bool some_nonzero = false;
    for (size_t s = 0; s < c.segment_starts.size(); ++s) {
      const int t = c.segment_starts[s];
      const bool episode_start = t == 0 || c.terminals[t - 1];
      float norm = 0;
      for (int k = 0; k < n * h; ++k) norm += std::abs(c.segment_hidden[s * n * h + k]);
      if (episode_start) {
        EXPECT_EQ(norm, 0.0f) << "segment " << s;
      }
      some_nonzero |= norm > 0;
    }
    EXPECT_TRUE(some_nonzero);
    for (float lp : c.log_probs) EXPECT_LE(lp, 0.0f);
  }
  EXPECT_EQ(worker.env_steps(), total);
}

TEST(BcSampler, EpochVisitsSegmentsInOrderUntilBOrFewerRemain) {
  const std::vector<int> lengths = {20, 5, 9, 16, 3, 8};
  BcSampler sampler(lengths, 8, 2, 1);
  EXPECT_EQ(sampler.num_segments(), 3 + 1 + 2 + 2 + 1 + 1);
  std::vector<int> next_expected(lengths.size(), 0);
  std::vector<int64_t> first_step = {0, 20, 25, 34, 50, 53};
  bool new_epoch = false;
  int batches = 0;
  while (!sampler.EpochDone(2)) {
    auto batch = sampler.Next(2, &new_epoch);
    ASSERT_EQ(batch.size(), 2u);
    EXPECT_FALSE(new_epoch);
    std::set<int> distinct;
    for (const auto& s : batch) {
      distinct.insert(s.trajectory);
      EXPECT_EQ(s.first_step, first_step[s.trajectory] + 8 * next_expected[s.trajectory]);
      ++next_expected[s.trajectory];
    }
    EXPECT_EQ(distinct.size(), 2u);
    ++batches;
  }
  EXPECT_GT(batches, 0);
  sampler.Next(2, &new_epoch);
  EXPECT_TRUE(new_epoch);
  EXPECT_TRUE(BcSampler({4, 4}, 8, 1, 0).Next(2).empty());  // needs more than B trajectories
}

TEST(WeightsFile, RoundTripsBitExactlyAndRejectsCorruption) {
  const std::string dir = TempDir("weights");
  core::FlatWeights w;
  w.layout_hash = 0x1234567890abcdefull;
  w.values = {0.0f, -0.0f, 1.5f, 1e-40f, -3.25f};
  ASSERT_TRUE(model::WriteWeightsFile(dir + "/w.bin", w).ok());
  auto r = model::ReadWeightsFile(dir + "/w.bin");
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->layout_hash, w.layout_hash);
  EXPECT_EQ(0, std::memcmp(r->values.data(), w.values.data(), sizeof(float) * w.values.size()));
  std::filesystem::resize_file(dir + "/w.bin", 30);
  auto cut = model::ReadWeightsFile(dir + "/w.bin");
  EXPECT_FALSE(cut.ok());
  EXPECT_NE(cut.status().message().find("w.bin"), std::string::npos);
}

// A count so large that 28 + 4 * count wraps to the file's size, with a valid CRC: refused, not
// a std::length_error abort. Non-finite weights are refused too, naming the file.
TEST(WeightsFile, RejectsAnOverflowingCountAndNonFiniteValues) {
  const std::string dir = TempDir("weights_bad");
  core::FlatWeights w;
  w.layout_hash = 7;
  w.values = {1.0f, 2.0f, 3.0f, 4.0f};
  ASSERT_TRUE(model::WriteWeightsFile(dir + "/w.bin", w).ok());
  std::string data;
  {
    std::ifstream in(dir + "/w.bin", std::ios::binary);
    data.assign(std::istreambuf_iterator<char>(in), {});
  }
  ASSERT_EQ(data.size(), 44u);
  const uint64_t count = 4 + (uint64_t{1} << 62);  // 4 * count wraps to 16
  std::memcpy(data.data() + 16, &count, 8);
  const uint32_t crc = Crc32(data.data(), data.size() - 4);
  std::memcpy(data.data() + data.size() - 4, &crc, 4);
  ASSERT_TRUE(WriteFileAtomically(dir + "/huge.bin", data).ok());
  auto huge = model::ReadWeightsFile(dir + "/huge.bin");
  ASSERT_FALSE(huge.ok());
  EXPECT_NE(huge.status().message().find("huge.bin"), std::string::npos);

  for (float bad : {std::nanf(""), std::numeric_limits<float>::infinity()}) {
    w.values[2] = bad;
    ASSERT_TRUE(model::WriteWeightsFile(dir + "/nan.bin", w).ok());
    auto r = model::ReadWeightsFile(dir + "/nan.bin");
    ASSERT_FALSE(r.ok());
    EXPECT_NE(r.status().message().find("nan.bin"), std::string::npos) << r.status().message();
    EXPECT_NE(r.status().message().find("weight 2"), std::string::npos) << r.status().message();
  }
}

// --resume keeps metrics.csv's rows up to the checkpoint; a malformed row is an error naming the
// file and line (std::stoll used to abort the process).
TEST(MetricsCsv, RowsUpToAnIterationAndMalformedRowsNamed) {
  const std::string dir = TempDir("metrics");
  const std::string path = dir + "/metrics.csv";
  auto none = learner::MetricsCsvRowsUpTo(dir + "/missing.csv", 5);
  ASSERT_TRUE(none.ok());
  EXPECT_TRUE(none->empty());
  std::ofstream(path) << "iteration,env_steps\n0,10\n1,20\n2,30\n";
  auto rows = learner::MetricsCsvRowsUpTo(path, 1);
  ASSERT_TRUE(rows.ok()) << rows.status().ToString();
  EXPECT_EQ(*rows, (std::vector<std::string>{"0,10", "1,20"}));
  for (const char* bad : {"x1,20", ",20", "1.5,20", "99999999999999999999999,1"}) {
    std::ofstream(path) << "iteration,env_steps\n0,10\n" << bad << "\n";
    auto r = learner::MetricsCsvRowsUpTo(path, 1);
    ASSERT_FALSE(r.ok()) << bad;
    EXPECT_NE(r.status().message().find(path + ":3:"), std::string::npos) << r.status().message();
  }
}

TEST(Learner, CheckpointRestoresTheExactTrainingState) {
  auto spec = *core::MakeEnvSpec("pp_easy");
  auto config = *core::ReferenceTrainerConfig("pp_easy", core::Method::kMixture);
  config.rollout_steps = 256;
  config.num_envs = 4;
  auto episodes = *envs::GenerateDemos(spec, 600, 1);
  envs::Demonstrations demos;
  demos.header = envs::MakeDemoHeader(*spec, proto::DEMO_SOURCE_HEURISTIC, "heuristic", 1);
  demos.episodes = episodes;
  auto a = Learner::Create(config, spec, &demos).value();
  actor::RolloutWorker worker(spec, config.model, config.num_envs, 8, 5);
  const auto first = worker.Collect(config.rollout_steps);
  a->RunIteration(first);
  const std::string dir = TempDir("ckpt");
  ASSERT_TRUE(a->Save(dir).ok());
  auto b = Learner::Create(config, spec, &demos).value();
  ASSERT_TRUE(b->Load(dir).ok());
  EXPECT_EQ(b->version(), a->version());
  EXPECT_EQ(b->PolicyWeights().values, a->PolicyWeights().values);
  // Both continue identically on the same data.
  ASSERT_TRUE(worker.SetWeights(a->PolicyWeights(), a->version()).ok());
  const auto second = worker.Collect(config.rollout_steps);
  const IterationMetrics ma = a->RunIteration(second);
  const IterationMetrics mb = b->RunIteration(second);
  EXPECT_EQ(ma.policy_loss, mb.policy_loss);
  EXPECT_EQ(ma.discriminator_loss, mb.discriminator_loss);
  EXPECT_EQ(a->PolicyWeights().values, b->PolicyWeights().values);
  // A checkpoint of another layout is refused.
  auto other = *core::ReferenceTrainerConfig("pp_easy", core::Method::kNcMaGail);
  auto c = Learner::Create(other, spec, &demos).value();
  EXPECT_FALSE(c->Load(dir).ok());
}

TEST(TrainerConfig, Q5AndQ6FieldsResolveAndRoundTrip) {
  proto::TrainConfig file;
  auto reference = core::ResolveTrainerConfig(file, "fc_medium", "mixture");
  ASSERT_TRUE(reference.ok()) << reference.status().ToString();
  EXPECT_FALSE(reference->model.mim_detach_target);  // reference behaviour
  EXPECT_TRUE(reference->q6_first_std_is_mean);
  file.set_mim_detach_target(true);
  file.set_q6_first_std_is_mean(false);
  auto changed = core::ResolveTrainerConfig(file, "fc_medium", "mixture");
  ASSERT_TRUE(changed.ok()) << changed.status().ToString();
  EXPECT_TRUE(changed->model.mim_detach_target);
  EXPECT_FALSE(changed->q6_first_std_is_mean);
  proto::TrainConfig written;
  ToProto(*changed, &written);
  ASSERT_TRUE(written.has_mim_detach_target() && written.has_q6_first_std_is_mean());
  EXPECT_TRUE(written.mim_detach_target());
  EXPECT_FALSE(written.q6_first_std_is_mean());
  auto again = core::ResolveTrainerConfig(written, "", "");
  ASSERT_TRUE(again.ok()) << again.status().ToString();
  EXPECT_TRUE(again->model.mim_detach_target);
  EXPECT_FALSE(again->q6_first_std_is_mean);
}

// The learner's normaliser follows q6_first_std_is_mean: on the first rollout of a MARL run the
// quirk turns each agent's first (negative) reward into +1, the fix keeps it; later steps agree.
TEST(Learner, Q6ChangesOnlyTheFirstNormalisedRewards) {
  auto spec = *core::MakeEnvSpec("pp_easy");
  auto config = *core::ReferenceTrainerConfig("pp_easy", core::Method::kMarl);
  config.rollout_steps = 128;
  config.num_envs = 2;
  config.epochs = 1;
  actor::RolloutWorker worker(spec, config.model, config.num_envs, 8, 2);
  const auto chunks = worker.Collect(config.rollout_steps);
  auto quirk = Learner::Create(config, spec, nullptr).value();
  config.q6_first_std_is_mean = false;
  auto fixed = Learner::Create(config, spec, nullptr).value();
  const IterationMetrics mq = quirk->RunIteration(chunks);
  const IterationMetrics mf = fixed->RunIteration(chunks);
  int64_t steps = 0;
  for (const auto& c : chunks) steps += c.length;
  const int n = spec->num_agents();
  // First rewards of the stream: r / r = 1 (quirk) vs r (fixed) for each agent.
  double diff = 0;
  for (int i = 0; i < n; ++i) {
    const double r = chunks[0].env_rewards[i];
    diff += r != 0 ? 1.0 - r : 0.0;
  }
  EXPECT_GT(diff, 0.0);
  EXPECT_NEAR(mq.mean_reward - mf.mean_reward, diff / (static_cast<double>(steps) * n), 1e-5);
}

}  // namespace
}  // namespace mixture::learner
