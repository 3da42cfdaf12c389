// Every message type round-trips through a real DDS participant in another process (the
// dds_echo helper republishes what it receives), weights at the size of the largest model
// (fc_hard MixTURE) reach a late-joining process, and runs in other partitions are invisible.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <numeric>

#include "common/dds/dds.h"
#include "common/dds/messages.h"
#include "core/env_spec.h"
#include "core/policy_layout.h"
#include "core/trainer_config.h"
#include "tests/common/dds/dds_test_util.h"

namespace mixture {
namespace {

using testing::Process;

class RoundTrip : public ::testing::Test {
 protected:
  void SetUp() override {
    testing::UseLoopbackProfile();
    run_ = testing::UniqueRunId("rt");
    dir_ = testing::TempDir("rt");
    auto a = dds::Participant::Create(-1, dds::RunPartition(run_));
    auto b = dds::Participant::Create(-1, dds::RunPartition(run_ + ".echo"));
    ASSERT_TRUE(a.ok() && b.ok());
    out_ = std::move(*a);
    back_ = std::move(*b);
  }
  void StartEcho() {
    echo_.Start(DDS_ECHO_BIN, {run_, "60"}, dir_ + "/echo.log");
  }
  // Writes `sample` until the echo's copy arrives, then checks it. The echo's writer may match
  // this process's reader only after it republished (discovery is not symmetric in time), and
  // a volatile or best-effort copy sent before that is lost: so the sample is written again
  // each time a second passes without a copy (blocking on the reader in between).
  template <typename T, typename Check>
  void Expect(const T& sample, Check check, double timeout = 20) {
    auto w = dds::Writer<T>::Create(*out_);
    auto r = dds::Reader<T>::Create(*back_);
    ASSERT_TRUE(w.ok() && r.ok());
    ASSERT_TRUE(w->WaitForReaders(1, DDS_SECS(10)).ok());
    bool got = false;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout);
    while (!got && std::chrono::steady_clock::now() < deadline) {
      ASSERT_TRUE(w->Write(sample).ok());
      bool ready = false;
      ASSERT_TRUE(r->Wait(DDS_SECS(1), &ready).ok());
      ASSERT_TRUE(r->Take(16, [&](const T& s, const dds::SampleInfo& info) {
                     if (!info.valid_data || got) return;
                     check(s);
                     got = true;
                   }).ok());
    }
    EXPECT_TRUE(got) << "no echo of " << dds::TopicName(dds::TopicOf<T>::kTopic);
  }

  std::string run_, dir_;
  std::unique_ptr<dds::Participant> out_, back_;
  Process echo_;
};

TEST_F(RoundTrip, EveryMessageType) {
  StartEcho();
  auto spec = *core::MakeEnvSpec("pp_easy");
  const dds::ChunkShape shape = dds::MakeChunkShape(*spec, 0, 64, 0x1234abcdULL);
  // Trajectory: two episodes (2 + 3 steps), segments at 0 and 2.
  core::TrajectoryChunk c;
  c.env_index = 3;
  c.policy_version = 7;
  c.length = 5;
  const int N = shape.num_agents;
  for (int i = 0; i < 5 * shape.obs_size; ++i) c.obs.push_back(0.25f * (i % 17));
  for (int i = 0; i < 5 * N; ++i) {
    c.actions.push_back(i % 5);
    c.log_probs.push_back(-0.1f * i);
    c.env_rewards.push_back(i % 2 ? -0.05f : 0.f);
  }
  c.terminals = {0, 1, 0, 0, 1};
  c.segment_starts = {0, 2};
  c.segment_hidden.assign(2 * N * 64, 0.5f);
  c.episode_lengths = {2, 3};
  c.episode_won = {1, 0};
  mixture_msg_Trajectory tm;
  dds::ToMessage(c, 4, 99, shape, &tm);
  ASSERT_TRUE(dds::ValidateTrajectory(tm, shape).ok());
  Expect(tm, [&](const mixture_msg_Trajectory& m) {
    EXPECT_TRUE(dds::ValidateTrajectory(m, shape).ok());
    EXPECT_EQ(m.actor_id, 4);
    EXPECT_EQ(m.seq, 99);
    const core::TrajectoryChunk back = dds::FromMessage(m);
    EXPECT_EQ(back.obs, c.obs);
    EXPECT_EQ(back.actions, c.actions);
    EXPECT_EQ(back.log_probs, c.log_probs);
    EXPECT_EQ(back.env_rewards, c.env_rewards);
    EXPECT_EQ(back.terminals, c.terminals);
    EXPECT_EQ(back.segment_starts, c.segment_starts);
    EXPECT_EQ(back.segment_hidden, c.segment_hidden);
    EXPECT_EQ(back.episode_lengths, c.episode_lengths);
    EXPECT_EQ(back.episode_won, c.episode_won);
    EXPECT_EQ(back.policy_version, 7);
    EXPECT_EQ(back.env_index, 3);
  });

  core::FlatWeights w;
  w.layout_hash = 42;
  w.values = {1.f, -2.f, 3.5f};
  mixture_msg_PolicyWeights wm;
  dds::ToMessage(w, 11, 10, 5000, "pp_easy", &wm);
  Expect(wm, [&](const mixture_msg_PolicyWeights& m) {
    EXPECT_TRUE(dds::ValidateWeights(m, 42, 3).ok());
    EXPECT_EQ(dds::CopyOut<float>(m.values), w.values);
    EXPECT_EQ(m.version, 11);
    EXPECT_EQ(m.env_steps, 5000);
  });

  mixture_msg_SampleRequest rq{};
  rq.learner_id = 2;
  rq.request_id = 17;
  rq.table = mixture_msg_TABLE_ONLINE;
  rq.team_steps = 4096;
  rq.current_version = 9;
  rq.min_policy_version = 8;
  rq.first_episode = 12;
  Expect(rq, [&](const mixture_msg_SampleRequest& m) {
    EXPECT_EQ(m.request_id, 17);
    EXPECT_EQ(m.team_steps, 4096);
    EXPECT_EQ(m.min_policy_version, 8);
    EXPECT_EQ(m.first_episode, 12);
    EXPECT_EQ(m.table, mixture_msg_TABLE_ONLINE);
  });

  auto header = envs::MakeDemoHeader(*spec, proto::DEMO_SOURCE_HUMAN, "test", 0);
  proto::DemoEpisode ep;
  ep.set_length(2);
  ep.set_won(true);
  for (int i = 0; i < 2 * spec->total_obs_size; ++i) ep.add_obs(i % 2);
  for (int i = 0; i < 2 * N; ++i) ep.add_actions(i % 5);
  mixture_msg_Demonstration dm;
  dds::ToMessage(ep, 5, 0, header, &dm);
  Expect(dm, [&](const mixture_msg_Demonstration& m) {
    auto e = dds::FromMessage(m, header);
    ASSERT_TRUE(e.ok()) << e.status().ToString();
    EXPECT_EQ(e->origin(), "5:0");  // a live sample's identity
    proto::DemoEpisode with_origin = ep;
    with_origin.set_origin("5:0");
    EXPECT_EQ(e->SerializeAsString(), with_origin.SerializeAsString());
  });

  mixture_msg_SampleBatch bm{};
  bm.learner_id = 2;
  bm.request_id = 17;
  bm.chunks._buffer = &tm;
  bm.chunks._length = bm.chunks._maximum = 1;
  bm.demos._buffer = &dm;
  bm.demos._length = bm.demos._maximum = 1;
  Expect(bm, [&](const mixture_msg_SampleBatch& m) {
    ASSERT_EQ(m.chunks._length, 1u);
    ASSERT_EQ(m.demos._length, 1u);
    EXPECT_TRUE(dds::ValidateTrajectory(m.chunks._buffer[0], shape).ok());
    EXPECT_EQ(dds::FromMessage(m.chunks._buffer[0]).obs, c.obs);
    EXPECT_TRUE(dds::FromMessage(m.demos._buffer[0], header).ok());
  });

  dds::MetricsMessage mm("actor", "3");
  mm.Set("steps_per_second", 1234.5).Set("policy_version", 6);
  Expect(mm.Build(77), [&](const mixture_msg_Metrics& m) {
    EXPECT_STREQ(m.source, "actor/3");
    EXPECT_EQ(m.step, 77);
    auto v = dds::MetricValues(m);
    EXPECT_EQ(v["steps_per_second"], 1234.5);
    EXPECT_EQ(v["policy_version"], 6);
  });

  mixture_msg_Control cm{};
  cm.generation = 5;
  cm.command = mixture_msg_COMMAND_CHECKPOINT;
  Expect(cm, [&](const mixture_msg_Control& m) {
    EXPECT_EQ(m.generation, 5);
    EXPECT_EQ(m.command, mixture_msg_COMMAND_CHECKPOINT);
  });
}

TEST_F(RoundTrip, LargestModelWeightsReachALateJoiner) {
  auto config = core::ReferenceTrainerConfig("fc_hard", core::Method::kMixture);
  ASSERT_TRUE(config.ok());
  auto spec = *core::MakeEnvSpec("fc_hard");
  const core::PolicyLayoutInfo layout = core::PolicyLayout(*spec, config->model);
  // The broadcast is the policy part of the model (about 1.8 M of fc_hard MixTURE's 2.3 M
  // parameters with critic and discriminator); the test sends 2.4 M floats, more than the
  // whole model, through the same path.
  EXPECT_GT(layout.num_values, 1500000);
  const int64_t count = 2400000;
  core::FlatWeights w;
  w.layout_hash = layout.layout_hash;
  w.values.resize(count);
  for (size_t i = 0; i < w.values.size(); ++i) w.values[i] = std::sin(0.001 * i);
  mixture_msg_PolicyWeights wm;
  dds::ToMessage(w, 3, 3, 0, "fc_hard", &wm);
  // Published before the other process exists: transient-local delivers it on joining.
  auto writer = dds::Writer<mixture_msg_PolicyWeights>::Create(*out_);
  ASSERT_TRUE(writer.ok());
  ASSERT_TRUE(writer->Write(wm).ok());
  auto reader = dds::Reader<mixture_msg_PolicyWeights>::Create(*back_);
  ASSERT_TRUE(reader.ok());
  const auto t0 = std::chrono::steady_clock::now();
  StartEcho();
  bool got = false;
  while (!got && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(30)) {
    bool ready = false;
    ASSERT_TRUE(reader->Wait(DDS_SECS(1), &ready).ok());
    ASSERT_TRUE(reader->Take(4, [&](const mixture_msg_PolicyWeights& m, const dds::SampleInfo& info) {
                   if (!info.valid_data) return;
                   EXPECT_TRUE(dds::ValidateWeights(m, layout.layout_hash, count).ok());
                   EXPECT_EQ(std::memcmp(m.values._buffer, w.values.data(), 4 * w.values.size()), 0);
                   EXPECT_EQ(m.version, 3);
                   got = true;
                 }).ok());
  }
  EXPECT_TRUE(got) << "the late joiner never got the " << count << " weights";
  std::printf("weights of %lld floats (%.1f MB) reached the late joiner and came back in %.2f s\n",
              static_cast<long long>(count), count * 4 / 1e6,
              std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
}

TEST_F(RoundTrip, OtherRunsPartitionIsInvisible) {
  StartEcho();
  // A second run on the same domain: its samples must never reach this run's echo.
  auto other = dds::Participant::Create(-1, dds::RunPartition(run_ + "-other"));
  ASSERT_TRUE(other.ok());
  auto foreign = dds::Writer<mixture_msg_Control>::Create(**other);
  auto back = dds::Reader<mixture_msg_Control>::Create(*back_);
  ASSERT_TRUE(foreign.ok() && back.ok());
  // Same run: arrives (the echo is up, and its reader of this run has been discovered).
  mixture_msg_Control mine{};
  mine.generation = 2;
  mine.command = mixture_msg_COMMAND_RUN;
  Expect(mine, [&](const mixture_msg_Control& m) { EXPECT_EQ(m.generation, 2); });
  // Other run: its writer matches none of the echo's readers, so what it writes goes nowhere.
  EXPECT_EQ(*foreign->MatchedReaders(), 0) << "a reader of another partition matched";
  mixture_msg_Control cm{};
  cm.generation = 1;
  cm.command = mixture_msg_COMMAND_STOP;
  for (int i = 0; i < 5; ++i) ASSERT_TRUE(foreign->Write(cm).ok());
  ASSERT_TRUE(foreign->WaitForAcks(DDS_SECS(5)).ok());
  // A later sample of this run, acknowledged by the echo, comes back; the other run's never.
  auto w = dds::Writer<mixture_msg_Control>::Create(*out_);
  ASSERT_TRUE(w.ok() && w->WaitForReaders(1, DDS_SECS(10)).ok());
  mine.generation = 3;
  ASSERT_TRUE(w->Write(mine).ok());
  ASSERT_TRUE(w->WaitForAcks(DDS_SECS(10)).ok());
  int foreign_seen = 0;
  bool came_back = false;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (!came_back && std::chrono::steady_clock::now() < deadline) {
    bool ready = false;
    ASSERT_TRUE(back->Wait(DDS_SECS(1), &ready).ok());
    ASSERT_TRUE(back->Take(64, [&](const mixture_msg_Control& m, const dds::SampleInfo& info) {
                   if (info.valid_data && m.generation == 1) ++foreign_seen;
                   if (info.valid_data && m.generation == 3) came_back = true;
                 }).ok());
  }
  EXPECT_TRUE(came_back) << "the echo never returned generation 3";
  EXPECT_EQ(foreign_seen, 0);
  EXPECT_EQ(*foreign->MatchedReaders(), 0);
}

}  // namespace
}  // namespace mixture
