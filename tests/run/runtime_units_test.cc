// Replay tables, the rate limiter and sample validation (Trajectory, PolicyWeights,
// SampleRequest, Control), without DDS traffic; live demonstrations: their identity (origin)
// through the messages, the replay's de-duplication, and a Learner that adds episodes while it
// trains and resumes from a shorter checkpoint; a state file whose tensors reach past its bytes
// is refused; a Control topic that can no longer be read stops a role with that error, and a
// malformed Control is refused.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <limits>
#include <unistd.h>

#include "common/dds/dds.h"
#include "common/dds/messages.h"
#include "common/dds/runtime.h"
#include "envs/demos/demo_gen.h"
#include "core/env_spec.h"
#include "envs/heuristics/kmeans.h"
#include "learner/learner.h"
#include "actor/rollout_worker.h"
#include "core/trainer_config.h"
#include "replay/tables.h"

namespace mixture {
namespace {

core::TrajectoryChunk Chunk(int length, int64_t version) {
  core::TrajectoryChunk c;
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
    spec_ = *core::MakeEnvSpec("pp_easy");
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
  std::shared_ptr<const core::EnvSpec> spec_;
  dds::ChunkShape shape_;
  core::TrajectoryChunk c_;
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
  core::FlatWeights w;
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

// An enum field set to a value no enumerator has, as a peer's bytes can carry it.
template <typename E>
void SetRawEnum(E* field, int32_t value) {
  std::memcpy(field, &value, sizeof(value));
}

mixture_msg_SampleRequest Request(mixture_msg_Table table) {
  mixture_msg_SampleRequest r{};
  r.learner_id = 0;
  r.request_id = dds::NowNs() / 1000 + 1;  // as learner/learner_service.cc numbers them
  r.table = table;
  r.team_steps = table == mixture_msg_TABLE_EXPERT ? 0 : 256;
  r.current_version = 3;
  r.min_policy_version = 2;
  return r;
}

TEST(SampleRequestValidation, AcceptsWhatLearnersSend) {
  EXPECT_TRUE(dds::ValidateSampleRequest(Request(mixture_msg_TABLE_EXPERT)).ok());
  mixture_msg_SampleRequest r = Request(mixture_msg_TABLE_ONLINE);
  EXPECT_TRUE(dds::ValidateSampleRequest(r).ok());
  r.team_steps = dds::kMaxRequestTeamSteps;  // rollout_steps' bound
  r.min_policy_version = r.current_version;  // lag 0
  r.first_episode = -4;                      // ignored by TABLE_ONLINE
  EXPECT_TRUE(dds::ValidateSampleRequest(r).ok()) << dds::ValidateSampleRequest(r).ToString();
  r = Request(mixture_msg_TABLE_EXPERT);
  r.current_version = r.min_policy_version = 0;  // a learner before its first version
  r.first_episode = 12;
  r.request_id = 1;
  EXPECT_TRUE(dds::ValidateSampleRequest(r).ok()) << dds::ValidateSampleRequest(r).ToString();
}

TEST(SampleRequestValidation, RefusesEachBadFieldNamingIt) {
  auto expect_bad = [](const mixture_msg_SampleRequest& r, const char* field) {
    const Status st = dds::ValidateSampleRequest(r);
    EXPECT_FALSE(st.ok()) << field;
    EXPECT_EQ(st.message().rfind(field, 0), 0u) << field << ": " << st.message();
  };
  mixture_msg_SampleRequest r = Request(mixture_msg_TABLE_ONLINE);
  r.learner_id = -1;
  expect_bad(r, "learner_id");
  r = Request(mixture_msg_TABLE_ONLINE);
  r.request_id = 0;
  expect_bad(r, "request_id");
  r = Request(mixture_msg_TABLE_ONLINE);
  SetRawEnum(&r.table, 2);
  expect_bad(r, "table");
  SetRawEnum(&r.table, -1);
  expect_bad(r, "table");
  r = Request(mixture_msg_TABLE_ONLINE);
  r.team_steps = -1;
  expect_bad(r, "team_steps");
  r.team_steps = dds::kMaxRequestTeamSteps + 1;
  expect_bad(r, "team_steps");
  r = Request(mixture_msg_TABLE_ONLINE);
  r.current_version = -1;
  r.min_policy_version = -1;
  expect_bad(r, "current_version");
  r = Request(mixture_msg_TABLE_ONLINE);
  r.min_policy_version = -1;
  expect_bad(r, "min_policy_version");
  r.min_policy_version = r.current_version + 1;
  expect_bad(r, "min_policy_version");
  r = Request(mixture_msg_TABLE_EXPERT);
  r.first_episode = -1;
  expect_bad(r, "first_episode");
}

TEST(ControlValidation, AcceptsEveryCommandAndRefusesOthersOrNoGeneration) {
  mixture_msg_Control c{};
  for (mixture_msg_Command command :
       {mixture_msg_COMMAND_RUN, mixture_msg_COMMAND_STOP, mixture_msg_COMMAND_CHECKPOINT}) {
    for (int64_t generation : {int64_t{1}, dds::NowNs(), std::numeric_limits<int64_t>::max()}) {
      c.command = command;
      c.generation = generation;
      EXPECT_TRUE(dds::ValidateControl(c).ok()) << dds::ValidateControl(c).ToString();
    }
  }
  for (int64_t generation : {int64_t{0}, int64_t{-1}, std::numeric_limits<int64_t>::min()}) {
    c.generation = generation;
    const Status st = dds::ValidateControl(c);
    EXPECT_EQ(st.message().rfind("generation", 0), 0u) << generation << ": " << st.ToString();
  }
  c.generation = 1;
  for (int32_t command : {3, -1, 1 << 30}) {
    SetRawEnum(&c.command, command);
    const Status st = dds::ValidateControl(c);
    EXPECT_EQ(st.message().rfind("command", 0), 0u) << command << ": " << st.ToString();
  }
}

TEST(DropCounter, CountsPerSource) {
  dds::DropCounter d("Trajectory");
  d.Drop("actor 1", InvalidArgumentError("x"));
  d.Drop("actor 1", InvalidArgumentError("x"));
  d.Drop("actor 2", InvalidArgumentError("y"));
  EXPECT_EQ(d.total(), 3);
  EXPECT_EQ(d.by_source().at("actor 1"), 2);
}

envs::Demonstrations MakeDemos(std::shared_ptr<const core::EnvSpec> spec, int64_t steps, uint64_t seed,
                               int comm_size) {
  envs::Demonstrations d;
  d.episodes = *envs::GenerateDemos(spec, steps, seed);
  if (comm_size > 0) {
    EXPECT_TRUE(envs::AddHeuristicComm(*spec, &d.episodes, seed).ok());
  }
  d.header = envs::MakeDemoHeader(*spec, proto::DEMO_SOURCE_HEURISTIC, "heuristic", seed, comm_size);
  return d;
}

TEST(LiveDemonstrations, OriginTravelsThroughTheMessagesAndTheTableKeepsEachOnce) {
  auto spec = *core::MakeEnvSpec("pp_easy");
  const envs::Demonstrations d = MakeDemos(spec, 60, 3, 0);
  ASSERT_GE(d.episodes.size(), 2u);
  mixture_msg_Demonstration m;
  dds::ToMessage(d.episodes[0], 5, 3, d.header, &m);  // a publisher's sample
  auto live = dds::FromMessage(m, d.header);
  ASSERT_TRUE(live.ok()) << live.status().ToString();
  EXPECT_EQ(live->origin(), "5:3");
  // Stored episodes into a SampleBatch: with their origin, or -1 / their index from a file.
  dds::ToMessageWithOrigin(*live, 9, d.header, &m);
  EXPECT_EQ(m.source_id, 5);
  EXPECT_EQ(m.episode, 3);
  EXPECT_EQ(dds::FromMessage(m, d.header)->origin(), "5:3");
  dds::ToMessageWithOrigin(d.episodes[1], 9, d.header, &m);
  EXPECT_EQ(m.source_id, -1);
  EXPECT_EQ(m.episode, 9);
  EXPECT_EQ(dds::FromMessage(m, d.header)->origin(), "");
  int32_t source = 0;
  int64_t episode = 0;
  for (const char* bad : {"", ":1", "1:", "a:1", "1:2:3", "-1:2", "2147483648:0"}) {
    EXPECT_FALSE(dds::ParseDemoOrigin(bad, &source, &episode)) << bad;
  }
  // Every non-negative int32 source id (record derives 10-digit ones from its file's path).
  ASSERT_TRUE(dds::ParseDemoOrigin("2147483647:12", &source, &episode));
  EXPECT_EQ(source, 2147483647);
  EXPECT_EQ(episode, 12);

  replay::ExpertTable t;
  using Added = replay::ExpertTable::Added;
  EXPECT_EQ(t.Add(d.episodes[0]), Added::kYes);
  EXPECT_EQ(t.Add(d.episodes[0]), Added::kYes) << "episodes without origin (from a file) are all kept";
  EXPECT_EQ(t.Add(*live), Added::kYes);
  EXPECT_EQ(t.Add(*live), Added::kDuplicate) << "a live episode delivered again";
  EXPECT_TRUE(t.Has("5:3"));
  EXPECT_EQ(t.episodes().size(), 3u);
  EXPECT_EQ(t.steps(), 2 * d.episodes[0].length() + live->length());
}

TEST(LiveDemonstrations, LearnerAddsEpisodesWhileTrainingAndResumesFromAShorterCheckpoint) {
  auto spec = *core::MakeEnvSpec("pp_easy");
  const std::string dir = "/tmp/mixture_test_live_learner_" + std::to_string(getpid());
  ASSERT_EQ(std::system(("rm -rf " + dir + " && mkdir -p " + dir).c_str()), 0);
  // MixTURE (mixed discriminator, no messages) and MA-GAIL (demonstrated messages).
  for (core::Method method : {core::Method::kMixture, core::Method::kMaGail}) {
    SCOPED_TRACE(core::MethodName(method));
    core::TrainerConfig c = *core::ReferenceTrainerConfig("pp_easy", method);
    const int comm = c.model.comm_size;
    const envs::Demonstrations a = MakeDemos(spec, 300, 1, comm), b = MakeDemos(spec, 200, 2, comm);
    envs::Demonstrations ab = a;
    ab.episodes.insert(ab.episodes.end(), b.episodes.begin(), b.episodes.end());
    int64_t steps_a = 0, steps_b = 0;
    for (const auto& e : a.episodes) steps_a += e.length();
    for (const auto& e : b.episodes) steps_b += e.length();
    const int64_t eps_a = static_cast<int64_t>(a.episodes.size()), eps_b = static_cast<int64_t>(b.episodes.size());
    const std::string sub = dir + "/" + core::MethodName(method);

    auto l1 = *learner::Learner::Create(c, spec, &a);
    EXPECT_EQ(l1->demo_episodes(), eps_a);
    EXPECT_EQ(l1->demo_steps(), steps_a);
    ASSERT_TRUE(l1->Save(sub + "/a").ok());
    actor::RolloutWorker worker(spec, c.model, 4, c.segment_length, 7);
    ASSERT_TRUE(worker.SetWeights(l1->PolicyWeights(), 0).ok());
    const std::vector<core::TrajectoryChunk> chunks = worker.Collect(256);

    // An episode that does not fit the env is refused, and nothing is added.
    proto::DemoEpisode bad = b.episodes[0];
    bad.set_actions(0, 99);
    Status st = l1->AddDemonstrations({b.episodes[1], bad});
    EXPECT_FALSE(st.ok());
    EXPECT_NE(st.message().find("demonstration 1"), std::string::npos) << st.ToString();
    EXPECT_EQ(l1->demo_episodes(), eps_a);
    // The live episodes join the expert set; the next iteration trains on it.
    ASSERT_TRUE(l1->AddDemonstrations(b.episodes).ok());
    EXPECT_EQ(l1->demo_episodes(), eps_a + eps_b);
    EXPECT_EQ(l1->demo_steps(), steps_a + steps_b);
    const learner::IterationMetrics m = l1->RunIteration(chunks);
    EXPECT_TRUE(std::isfinite(m.discriminator_loss));
    EXPECT_GT(m.discriminator_loss, 0);
    ASSERT_TRUE(l1->Save(sub + "/ab").ok());

    // A learner with every episode resumes from the checkpoint made before the live ones came
    // (a learner restarted while the replay runs), and from the one made after.
    auto l2 = *learner::Learner::Create(c, spec, &ab);
    st = l2->Load(sub + "/a");
    ASSERT_TRUE(st.ok()) << st.ToString();
    EXPECT_EQ(l2->demo_steps(), steps_a + steps_b);
    EXPECT_TRUE(std::isfinite(l2->RunIteration(chunks).discriminator_loss));
    auto l3 = *learner::Learner::Create(c, spec, &ab);
    st = l3->Load(sub + "/ab");
    ASSERT_TRUE(st.ok()) << st.ToString();
    EXPECT_EQ(l3->version(), 1);
    // A learner holding fewer episodes than the checkpoint does not.
    auto l4 = *learner::Learner::Create(c, spec, &a);
    st = l4->Load(sub + "/ab");
    EXPECT_FALSE(st.ok());
    EXPECT_NE(st.message().find("other demonstrations"), std::string::npos) << st.ToString();
  }
  std::system(("rm -rf " + dir).c_str());
}

TEST(ControlWatcher, AFailedTakeStopsTheRoleWithTheError) {
  setenv("CYCLONEDDS_URI", "file://" MIXTURE_SOURCE_DIR "/deploy/cyclonedds.xml", 0);
  auto p = dds::Participant::Create(-1, dds::RunPartition("control-watcher-" + std::to_string(getpid())));
  ASSERT_TRUE(p.ok()) << p.status().ToString();
  auto w = dds::ControlWatcher::Create(**p);
  ASSERT_TRUE(w.ok()) << w.status().ToString();
  dds::ControlWatcher& watcher = **w;
  EXPECT_FALSE(watcher.Stopped());
  EXPECT_TRUE(watcher.error().ok());
  // The participant's tree (the watcher's reader with it) goes away under the watcher.
  ASSERT_EQ(dds_delete((*p)->handle()), DDS_RETCODE_OK);
  EXPECT_TRUE(watcher.Stopped());
  ASSERT_FALSE(watcher.error().ok());
  EXPECT_NE(watcher.error().message().find("Control topic"), std::string::npos)
      << watcher.error().ToString();
  EXPECT_TRUE(watcher.Stopped()) << "sticky";
  EXPECT_FALSE(watcher.checkpoint_requested());
}

// Under `mixture train` (MIXTURE_CONTROL_WRITER set to the orchestrator's writer) a role obeys
// only that writer, even when an outsider's STOP arrives first (a role started or restarted
// while a forged STOP is latched); the outsider's commands are counted as refused.
TEST(ControlWatcher, UnderTrainOnlyTheOrchestratorsWriterIsObeyed) {
  setenv("CYCLONEDDS_URI", "file://" MIXTURE_SOURCE_DIR "/deploy/cyclonedds.xml", 0);
  const std::string partition = dds::RunPartition("control-writer-" + std::to_string(getpid()));
  auto orchestrator = *dds::Participant::Create(-1, partition);
  auto outsider = *dds::Participant::Create(-1, partition);
  auto role = *dds::Participant::Create(-1, partition);
  auto mine = *dds::Writer<mixture_msg_Control>::Create(*orchestrator);
  auto forged = *dds::Writer<mixture_msg_Control>::Create(*outsider);
  ASSERT_FALSE(mine.Guid().empty());
  ASSERT_NE(mine.Guid(), forged.Guid());
  setenv("MIXTURE_CONTROL_WRITER", mine.Guid().c_str(), 1);
  auto w = dds::ControlWatcher::Create(*role);
  unsetenv("MIXTURE_CONTROL_WRITER");
  ASSERT_TRUE(w.ok()) << w.status().ToString();
  dds::ControlWatcher& watcher = **w;
  ASSERT_TRUE(forged.WaitForReaders(1, DDS_SECS(10)).ok());
  ASSERT_TRUE(mine.WaitForReaders(1, DDS_SECS(10)).ok());
  auto command = [](mixture_msg_Command c, int64_t generation) {
    mixture_msg_Control m{};
    m.command = c;
    m.generation = generation;
    return m;
  };
  ASSERT_TRUE(forged.Write(command(mixture_msg_COMMAND_STOP, 1000000)).ok());
  ASSERT_TRUE(forged.WaitForAcks(DDS_SECS(10)).ok());
  ASSERT_TRUE(mine.Write(command(mixture_msg_COMMAND_RUN, 1)).ok());
  ASSERT_TRUE(mine.WaitForAcks(DDS_SECS(10)).ok());
  EXPECT_FALSE(watcher.Stopped()) << "the outsider's STOP was obeyed";
  EXPECT_EQ(watcher.refused(), 1);
  ASSERT_TRUE(mine.Write(command(mixture_msg_COMMAND_STOP, 2)).ok());
  ASSERT_TRUE(mine.WaitForAcks(DDS_SECS(10)).ok());
  EXPECT_TRUE(watcher.Stopped()) << "the orchestrator's STOP was not obeyed";
}

// A malformed command of the role's own Control writer (no generation) is refused and counted,
// never obeyed and never pinning its writer.
TEST(ControlWatcher, AMalformedCommandIsRefusedAndCounted) {
  setenv("CYCLONEDDS_URI", "file://" MIXTURE_SOURCE_DIR "/deploy/cyclonedds.xml", 0);
  const std::string partition = dds::RunPartition("control-malformed-" + std::to_string(getpid()));
  auto orchestrator = *dds::Participant::Create(-1, partition);
  auto role = *dds::Participant::Create(-1, partition);
  auto writer = *dds::Writer<mixture_msg_Control>::Create(*orchestrator);
  auto w = dds::ControlWatcher::Create(*role);
  ASSERT_TRUE(w.ok()) << w.status().ToString();
  dds::ControlWatcher& watcher = **w;
  ASSERT_TRUE(writer.WaitForReaders(1, DDS_SECS(10)).ok());
  for (int64_t generation : {int64_t{0}, int64_t{-5}}) {
    mixture_msg_Control stop{};
    stop.command = mixture_msg_COMMAND_STOP;
    stop.generation = generation;
    ASSERT_TRUE(writer.Write(stop).ok());
    ASSERT_TRUE(writer.WaitForAcks(DDS_SECS(10)).ok());
    EXPECT_FALSE(watcher.Stopped()) << "a STOP of generation " << generation << " was obeyed";
  }
  EXPECT_EQ(watcher.refused(), 2);
  mixture_msg_Control stop{};
  stop.command = mixture_msg_COMMAND_STOP;
  stop.generation = 1;
  ASSERT_TRUE(writer.Write(stop).ok());
  ASSERT_TRUE(writer.WaitForAcks(DDS_SECS(10)).ok());
  EXPECT_TRUE(watcher.Stopped()) << "a well-formed STOP was not obeyed";
  EXPECT_EQ(watcher.refused(), 2);
}

}  // namespace
}  // namespace mixture
