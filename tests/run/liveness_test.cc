// On-policy liveness of a distributed run (docs/protocol.md, Backpressure): real replay and
// actor processes on loopback DDS, driven by a test participant that plays the learner.
// (1) At --max-policy-lag 0 the replay's rate limiter must not throw away the next version's
// chunks because the previous version's surplus fills the table: the learner's request for the
// new version is answered, and the throttle still bounds what is stored. (2) An actor whose
// version's share is published starts it again when the learner repeats a request (the data
// it needs was lost), and not for a request seen once.
#include <gtest/gtest.h>

#include <chrono>
#include <thread>

#include "core/policy_layout.h"
#include "run/trainer.h"
#include "tests/common/dds/dds_test_util.h"

namespace mixture {
namespace {

using testing::MetricsWatch;
using testing::Process;
using testing::ValidChunk;

mixture_msg_Control RunCommand() {
  mixture_msg_Control c{};
  c.generation = 1;
  c.command = mixture_msg_COMMAND_RUN;
  return c;
}

mixture_msg_Control StopCommand() {
  mixture_msg_Control c{};
  c.generation = dds::NowNs();
  c.command = mixture_msg_COMMAND_STOP;
  return c;
}

mixture_msg_SampleRequest OnlineRequest(int64_t id, int64_t version, int64_t team_steps) {
  mixture_msg_SampleRequest r{};
  r.learner_id = 0;
  r.request_id = id;
  r.table = mixture_msg_TABLE_ONLINE;
  r.team_steps = team_steps;
  r.current_version = version;
  r.min_policy_version = version;  // lag 0
  return r;
}

// The run's config, layout and chunk shape, written to `dir`.
struct RunSetup {
  core::TrainerConfig config;
  core::PolicyLayoutInfo layout;
  dds::ChunkShape shape;
  std::string dir, cfg, demos, run;
};

RunSetup MakeSetup(const std::string& name, int64_t rollout_steps) {
  RunSetup s;
  s.dir = testing::TempDir(name);
  s.config = *core::ReferenceTrainerConfig("pp_easy", core::Method::kMixture);
  s.config.rollout_steps = rollout_steps;
  s.config.demo_steps = 500;
  EXPECT_TRUE(run::WriteRunConfig(s.config, s.dir).ok());
  auto spec = *core::MakeEnvSpec("pp_easy");
  auto demos = run::PrepareDemoFile(s.config, spec, s.dir);
  EXPECT_TRUE(demos.ok()) << demos.status().ToString();
  s.demos = demos.ok() ? *demos : "";
  s.layout = core::PolicyLayout(*spec, s.config.model);
  s.shape = dds::MakeChunkShape(*spec, 0, s.config.model.hidden, s.layout.layout_hash);
  s.cfg = s.dir + "/config.pbtxt";
  s.run = testing::UniqueRunId(name);
  return s;
}

void PublishWeights(dds::Writer<mixture_msg_PolicyWeights>& w, const RunSetup& s, int64_t version) {
  core::FlatWeights zeros;
  zeros.layout_hash = s.layout.layout_hash;
  zeros.values.assign(s.layout.num_values, 0.f);
  mixture_msg_PolicyWeights m;
  dds::ToMessage(zeros, version, version, 0, "pp_easy", &m);
  ASSERT_TRUE(w.Write(m).ok());
  ASSERT_TRUE(w.WaitForAcks(DDS_SECS(30)).ok());
}

// `count` valid 4-step chunks of `version`, acknowledged by the replay.
void PublishChunks(dds::Writer<mixture_msg_Trajectory>& w, const RunSetup& s, int64_t version, int count,
                   int64_t* seq) {
  const core::TrajectoryChunk chunk = ValidChunk(s.shape, version);  // the messages borrow it
  for (int i = 0; i < count; ++i) {
    mixture_msg_Trajectory t;
    dds::ToMessage(chunk, 7, (*seq)++, s.shape, &t);
    ASSERT_TRUE(w.Write(t).ok());
  }
  ASSERT_TRUE(w.WaitForAcks(DDS_SECS(30)).ok());
}

// Waits up to `seconds` for the batch answering `request_id`; its team steps per version, or
// an empty map when none came.
std::map<int64_t, int64_t> WaitForBatch(dds::Reader<mixture_msg_SampleBatch>& r, int64_t request_id, double seconds) {
  std::map<int64_t, int64_t> steps;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (steps.empty() && std::chrono::steady_clock::now() < deadline) {
    bool ready = false;
    (void)r.Wait(DDS_MSECS(100), &ready);
    (void)r.Take(8, [&](const mixture_msg_SampleBatch& b, const dds::SampleInfo& info) {
      if (!info.valid_data || b.request_id != request_id) return;
      for (uint32_t i = 0; i < b.chunks._length; ++i) steps[b.chunks._buffer[i].policy_version] += b.chunks._buffer[i].length;
    });
  }
  return steps;
}

TEST(Liveness, AtLagZeroThePreviousVersionsSurplusDoesNotCrowdOutTheNextVersion) {
  testing::UseLoopbackProfile();
  constexpr int64_t kR = 64;  // rollout_steps: 16 chunks of 4 steps; throttle after 2R inserted
  const RunSetup s = MakeSetup("liveness_replay", kR);
  auto own = *dds::Participant::Create(-1, dds::RunPartition(s.run));
  MetricsWatch metrics(*own);
  auto control = *dds::Writer<mixture_msg_Control>::Create(*own);
  ASSERT_TRUE(control.Write(RunCommand()).ok());
  Process replay(MIXTURE_BIN, {"replay", "--run-id", s.run, "--config", s.cfg, "--demos", s.demos,
                               "--max-policy-lag", "0"}, s.dir + "/replay.log");
  auto weights = *dds::Writer<mixture_msg_PolicyWeights>::Create(*own);
  auto chunks = *dds::Writer<mixture_msg_Trajectory>::Create(*own);
  auto requests = *dds::Writer<mixture_msg_SampleRequest>::Create(*own);
  auto batches = *dds::Reader<mixture_msg_SampleBatch>::Create(*own);
  ASSERT_TRUE(chunks.WaitForReaders(1, DDS_SECS(60)).ok()) << replay.log_text();
  ASSERT_TRUE(requests.WaitForReaders(1, DDS_SECS(30)).ok());
  ASSERT_TRUE(weights.WaitForReaders(1, DDS_SECS(30)).ok());
  int64_t seq = 0;

  // Version 0: one batch, then 1.5 batches of surplus (as a second actor's share leaves).
  PublishWeights(weights, s, 0);
  PublishChunks(chunks, s, 0, kR / 4, &seq);
  ASSERT_TRUE(requests.Write(OnlineRequest(1, 0, kR)).ok());
  ASSERT_EQ(WaitForBatch(batches, 1, 30)[0], kR) << replay.log_text();
  PublishChunks(chunks, s, 0, 3 * kR / 8, &seq);

  // Version 1: its whole share arrives after the surplus; the request for it is answered.
  PublishWeights(weights, s, 1);
  PublishChunks(chunks, s, 1, kR / 4, &seq);
  ASSERT_TRUE(requests.Write(OnlineRequest(2, 1, kR)).ok());
  const auto second = WaitForBatch(batches, 2, 15);
  ASSERT_EQ(second.size(), 1u) << "no batch of version 1: its chunks were throttled\n" << replay.log_text();
  EXPECT_EQ(second.begin()->first, 1);
  EXPECT_EQ(second.begin()->second, kR);

  // The throttle still bounds the table once the next request can be answered: of 3 batches
  // sent after a sample, 2 are inserted and the third is thrown away.
  PublishChunks(chunks, s, 1, 3 * kR / 4, &seq);
  auto got = [&](const char* name) { return metrics.Get("replay/0", name, 0); };
  // Sent: 2.5 R of version 0, R, then 3 R of version 1.
  ASSERT_TRUE(metrics.WaitFor(30, [&] { return got("inserted_steps") + got("throttled_steps") >= 6.5 * kR; }))
      << "inserted " << got("inserted_steps") << " throttled " << got("throttled_steps");
  EXPECT_EQ(got("throttled_steps"), kR);
  EXPECT_EQ(got("inserted_steps"), 5.5 * kR);
  EXPECT_EQ(got("online_steps"), 2 * kR);

  // A malformed request (its oldest version above its current one) is dropped and counted,
  // and answers nothing although the table could serve it.
  mixture_msg_SampleRequest bad = OnlineRequest(3, 1, kR);
  bad.min_policy_version = 5;
  ASSERT_TRUE(requests.Write(bad).ok());
  EXPECT_TRUE(metrics.WaitFor(10, [&] { return got("dropped_invalid") == 1; })) << got("dropped_invalid");
  EXPECT_TRUE(WaitForBatch(batches, 3, 2).empty());
  EXPECT_NE(replay.log_text().find("SampleRequest"), std::string::npos) << replay.log_text();
  ASSERT_TRUE(control.Write(StopCommand()).ok());
  EXPECT_EQ(replay.Wait(30), 0) << replay.log_text();
}

// Counts the team steps of each version the actor publishes.
class ChunkCounter {
 public:
  explicit ChunkCounter(const dds::Participant& p)
      : reader_(std::move(*dds::Reader<mixture_msg_Trajectory>::Create(p))) {}
  // Takes what arrives for `seconds`; returns the steps of `version` so far.
  int64_t Collect(double seconds, int64_t version) {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    while (std::chrono::steady_clock::now() < deadline) {
      bool ready = false;
      (void)reader_.Wait(DDS_MSECS(100), &ready);
      (void)reader_.Take(32, [&](const mixture_msg_Trajectory& t, const dds::SampleInfo& info) {
        if (info.valid_data) steps_[t.policy_version] += t.length;
      });
    }
    return steps_[version];
  }

 private:
  dds::Reader<mixture_msg_Trajectory> reader_;
  std::map<int64_t, int64_t> steps_;
};

TEST(Liveness, AnActorStartsItsShareAgainWhenTheLearnerRepeatsItsRequest) {
  testing::UseLoopbackProfile();
  constexpr int64_t kShare = 64;
  const RunSetup s = MakeSetup("liveness_actor", 4096);
  auto own = *dds::Participant::Create(-1, dds::RunPartition(s.run));
  MetricsWatch metrics(*own);
  auto control = *dds::Writer<mixture_msg_Control>::Create(*own);
  ASSERT_TRUE(control.Write(RunCommand()).ok());
  ChunkCounter counter(*own);
  auto weights = *dds::Writer<mixture_msg_PolicyWeights>::Create(*own);
  auto requests = *dds::Writer<mixture_msg_SampleRequest>::Create(*own);
  Process actor(MIXTURE_BIN, {"actor", "--run-id", s.run, "--config", s.cfg, "--id", "0", "--envs", "4",
                              "--collect-steps", "64", "--steps-per-version", std::to_string(kShare)},
                s.dir + "/actor.log");
  ASSERT_TRUE(requests.WaitForReaders(1, DDS_SECS(60)).ok()) << actor.log_text();
  ASSERT_TRUE(weights.WaitForReaders(1, DDS_SECS(30)).ok());
  PublishWeights(weights, s, 0);

  // The share: one collection of 64 team steps, then the actor waits for version 1.
  ASSERT_TRUE(metrics.WaitFor(60, [&] { return metrics.Get("actor/0", "env_steps", 0) >= kShare; }))
      << actor.log_text();
  const int64_t share = counter.Collect(3, 0);
  ASSERT_GE(share, kShare);
  EXPECT_EQ(metrics.Get("actor/0", "env_steps"), share) << "the actor went on past its share";

  // A request seen once is no reason for more data (the learner has not waited for it yet).
  ASSERT_TRUE(requests.Write(OnlineRequest(41, 0, 4096)).ok());
  EXPECT_EQ(counter.Collect(2, 0), share) << actor.log_text();

  // The same request again: the learner waited for it in vain; the actor sends its share again.
  ASSERT_TRUE(requests.Write(OnlineRequest(41, 0, 4096)).ok());
  EXPECT_GE(counter.Collect(5, 0), 2 * kShare) << actor.log_text();
  EXPECT_TRUE(metrics.WaitFor(10, [&] { return metrics.Get("actor/0", "renewed_shares") == 1; }))
      << metrics.Get("actor/0", "renewed_shares");
  EXPECT_NE(actor.log_text().find("the learner repeated its request for version 0"), std::string::npos)
      << actor.log_text();
  ASSERT_TRUE(control.Write(StopCommand()).ok());
  EXPECT_EQ(actor.Wait(30), 0) << actor.log_text();
}

}  // namespace
}  // namespace mixture
