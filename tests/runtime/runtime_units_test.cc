// Replay tables, the rate limiter and sample validation, without DDS traffic.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "common/messages.h"
#include "envs/env_spec.h"
#include "replay/tables.h"

namespace mixture {
namespace {

learner::TrajectoryChunk Chunk(int length, int64_t version) {
  learner::TrajectoryChunk c;
  c.length = length;
  c.policy_version = version;
  return c;
}

TEST(OnlineTable, FifoBoundedInTeamStepsAndCountsEvictions) {
  replay::OnlineTable t(100, 1);
  for (int i = 0; i < 5; ++i) t.Insert(Chunk(30, 0));  // 150 steps into a 100-step table
  EXPECT_EQ(t.size_steps(), 90);
  EXPECT_EQ(t.stats().evicted_chunks, 2);
  EXPECT_EQ(t.stats().evicted_steps, 60);
  EXPECT_TRUE(t.Sample(100, 0).empty()) << "fewer steps than requested: nothing removed";
  EXPECT_EQ(t.size_steps(), 90);
  auto got = t.Sample(50, 0);
  ASSERT_EQ(got.size(), 2u);
  EXPECT_EQ(t.size_steps(), 30);
}

TEST(OnlineTable, DropsChunksOlderThanTheLagAndSkipsOldVersionsWhenSampling) {
  replay::OnlineTable t(1000, 1);
  t.Insert(Chunk(10, 3));
  t.Insert(Chunk(10, 4));
  t.Insert(Chunk(10, 5));
  t.DropStale(5);  // keeps versions >= 4
  EXPECT_EQ(t.size_chunks(), 2);
  EXPECT_EQ(t.stats().stale_chunks, 1);
  auto got = t.Sample(10, 5);
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(got[0].policy_version, 5);
  EXPECT_EQ(t.size_steps(), 10);
}

TEST(RateLimiter, MinimumFillAndBoundedInsertsPerSample) {
  replay::RateLimiter r(100, 250);
  EXPECT_FALSE(r.CanSample(99));
  EXPECT_TRUE(r.CanSample(100));
  r.Inserted(200);
  EXPECT_TRUE(r.CanInsert());
  r.Inserted(60);
  EXPECT_FALSE(r.CanInsert());
  r.Sampled();
  EXPECT_TRUE(r.CanInsert());
}

class Validation : public ::testing::Test {
 protected:
  void SetUp() override {
    spec_ = *envs::MakeEnvSpec("pp_easy");
    shape_ = dds::MakeChunkShape(*spec_, 0, 8, 77);
    const int N = shape_.num_agents;
    c_.length = 3;
    c_.obs.assign(3 * shape_.obs_size, 0.f);
    c_.actions.assign(3 * N, 1);
    c_.log_probs.assign(3 * N, -1.f);
    c_.env_rewards.assign(3 * N, 0.f);
    c_.terminals = {0, 0, 1};
    c_.segment_starts = {0};
    c_.segment_hidden.assign(N * 8, 0.f);
    c_.episode_lengths = {3};
    c_.episode_won = {1};
  }
  Status Check() {
    mixture_msg_Trajectory m;
    dds::ToMessage(c_, 0, 0, shape_, &m);
    return dds::ValidateTrajectory(m, shape_);
  }
  std::shared_ptr<const envs::EnvSpec> spec_;
  dds::ChunkShape shape_;
  learner::TrajectoryChunk c_;
};

TEST_F(Validation, AcceptsAWellFormedChunk) { EXPECT_TRUE(Check().ok()) << Check().ToString(); }

TEST_F(Validation, RejectsEveryKindOfMalformedChunk) {
  auto expect_bad = [&](const char* what, const char* field) {
    Status st = Check();
    EXPECT_FALSE(st.ok()) << what;
    EXPECT_NE(st.message().find(field), std::string::npos) << what << ": " << st.message();
    SetUp();
  };
  c_.obs.pop_back();
  expect_bad("short obs", "obs");
  c_.obs.resize(c_.obs.size() * 100);
  expect_bad("oversized obs", "obs");
  c_.obs[5] = std::numeric_limits<float>::quiet_NaN();
  expect_bad("NaN", "not finite");
  c_.actions[0] = 9;
  expect_bad("action range", "actions[0]");
  c_.terminals = {0, 0, 0};
  expect_bad("no terminal", "terminal");
  c_.episode_lengths = {2};
  expect_bad("lengths", "episode_lengths");
  c_.segment_starts = {1};
  expect_bad("segments", "segment_starts");
  c_.segment_hidden.push_back(0);
  expect_bad("hidden", "segment_hidden");
  {
    mixture_msg_Trajectory m;
    dds::ToMessage(c_, 0, 0, shape_, &m);
    m.layout_hash = 78;  // another model's chunk
    Status st = dds::ValidateTrajectory(m, shape_);
    EXPECT_NE(st.message().find("layout_hash"), std::string::npos) << st.ToString();
  }
  c_.length = 1 << 20;
  expect_bad("length bound", "length");
}

TEST(WeightsValidation, RejectsWrongHashSizeAndNonFinite) {
  learner::FlatWeights w;
  w.layout_hash = 5;
  w.values = {1, 2, 3};
  mixture_msg_PolicyWeights m;
  dds::ToMessage(w, 1, 1, 0, "pp_easy", &m);
  EXPECT_TRUE(dds::ValidateWeights(m, 5, 3).ok());
  EXPECT_FALSE(dds::ValidateWeights(m, 6, 3).ok());
  EXPECT_FALSE(dds::ValidateWeights(m, 5, 4).ok());
  w.values[1] = INFINITY;
  dds::ToMessage(w, 1, 1, 0, "pp_easy", &m);
  EXPECT_FALSE(dds::ValidateWeights(m, 5, 3).ok());
}

TEST(DropCounter, CountsPerSource) {
  dds::DropCounter d("Trajectory");
  d.Drop("actor 1", InvalidArgumentError("x"));
  d.Drop("actor 1", InvalidArgumentError("x"));
  d.Drop("actor 2", InvalidArgumentError("y"));
  EXPECT_EQ(d.total(), 3);
  EXPECT_EQ(d.by_source().at("actor 1"), 2);
}

}  // namespace
}  // namespace mixture
