// Defence in depth without DDS Security (docs/security.md "Without security", docs/protocol.md
// Security, issue 15 §1): a run of real role processes on loopback DDS, a stopper that sends
// RUN first (as `mixture train` does), and an outsider participant in the run's partition. The
// outsider's weights (a valid version just ahead, and a huge one), its STOP and its chunks
// ahead of the newest weights are refused and counted, the real learner's weights are taken;
// then the learner is killed with -9 and restarted from its checkpoint (a new writer), and
// the roles follow it; the stopper's STOP stops every role.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <thread>
#include <string>

#include "core/policy_layout.h"
#include "run/trainer.h"
#include "tests/common/dds/dds_test_util.h"
#include "tests/common/proc_util.h"

namespace mixture {
namespace {

using testing::MetricsWatch;
using testing::Process;

std::vector<std::string> RoleArgs(const std::string& role, const std::string& run,
                                  std::vector<std::string> more) {
  std::vector<std::string> a = {role, "--run-id", run};
  a.insert(a.end(), more.begin(), more.end());
  return a;
}

mixture_msg_Control Command(mixture_msg_Command command, int64_t generation) {
  mixture_msg_Control c{};
  c.generation = generation;
  c.command = command;
  return c;
}

using testing::ValidChunk;

TEST(Defence, ForgedWeightsStopAndChunksAreRefusedAndARestartedLearnerIsFollowed) {
  testing::UseLoopbackProfile();
  const std::string dir = testing::TempDir("defence");
  core::TrainerConfig c = *core::ReferenceTrainerConfig("pp_easy", core::Method::kMixture);
  c.iterations = 1000;
  c.eval_episodes = 10;
  c.eval_every = 1;
  c.demo_steps = 2000;
  ASSERT_TRUE(run::WriteRunConfig(c, dir).ok());
  auto spec = *core::MakeEnvSpec("pp_easy");
  const auto demos = run::PrepareDemoFile(c, spec, dir);
  ASSERT_TRUE(demos.ok()) << demos.status().ToString();
  const core::PolicyLayoutInfo layout = core::PolicyLayout(*spec, c.model);
  const dds::ChunkShape shape = dds::MakeChunkShape(*spec, 0, c.model.hidden, layout.layout_hash);
  const std::string run = testing::UniqueRunId("defence"), bin = MIXTURE_BIN, cfg = dir + "/config.pbtxt";

  // The legitimate stopper sends RUN before any role starts (latched), as the orchestrator does.
  auto own = *dds::Participant::Create(-1, dds::RunPartition(run));
  MetricsWatch metrics(*own);
  auto control = *dds::Writer<mixture_msg_Control>::Create(*own);
  ASSERT_TRUE(control.Write(Command(mixture_msg_COMMAND_RUN, 1)).ok());
  Process replay(bin, RoleArgs("replay", run, {"--config", cfg, "--demos", *demos}), dir + "/replay.log");
  auto learner_args = RoleArgs("learner", run, {"--dir", dir});
  auto learner = std::make_unique<Process>(bin, learner_args, dir + "/learner.log");
  // A share of 3 iterations per version: the batch the killed learner took with it is made up.
  const std::string share = std::to_string(3 * c.rollout_steps);
  Process actor(bin, RoleArgs("actor", run, {"--config", cfg, "--id", "0", "--envs", "8", "--steps-per-version", share}),
                dir + "/actor.log");
  Process eval(bin, RoleArgs("eval", run, {"--dir", dir}), dir + "/eval.log");
  auto get = [&](const char* source, const char* name) { return metrics.Get(source, name); };
  ASSERT_TRUE(metrics.WaitFor(180, [&] {
    return get("learner/0", "iteration") >= 1 && get("actor/0", "policy_version") >= 1 &&
           get("eval/0", "evaluated_version") >= 0;
  })) << learner->log_text() << actor.log_text();

  // The outsider: another participant, its own writers, valid samples.
  auto outsider = *dds::Participant::Create(-1, dds::RunPartition(run));
  auto forged_weights = *dds::Writer<mixture_msg_PolicyWeights>::Create(*outsider);
  auto forged_control = *dds::Writer<mixture_msg_Control>::Create(*outsider);
  auto forged_chunks = *dds::Writer<mixture_msg_Trajectory>::Create(*outsider);
  ASSERT_TRUE(forged_weights.WaitForReaders(3, DDS_SECS(30)).ok()) << "actor, eval and replay";
  ASSERT_TRUE(forged_control.WaitForReaders(4, DDS_SECS(30)).ok()) << "every role";
  ASSERT_TRUE(forged_chunks.WaitForReaders(1, DDS_SECS(30)).ok()) << "the replay";
  core::FlatWeights zeros;
  zeros.layout_hash = layout.layout_hash;
  zeros.values.assign(layout.num_values, 0.f);
  const int64_t near = static_cast<int64_t>(get("learner/0", "policy_version")) + 500;
  const int64_t huge = 1000000000000000LL;
  for (int64_t version : {near, huge}) {  // one at a time: the writer keeps the last sample only
    mixture_msg_PolicyWeights w;
    dds::ToMessage(zeros, version, version, 0, "pp_easy", &w);
    ASSERT_TRUE(forged_weights.Write(w).ok());
    ASSERT_TRUE(forged_weights.WaitForAcks(DDS_SECS(30)).ok());
  }
  ASSERT_TRUE(forged_control.Write(Command(mixture_msg_COMMAND_STOP, INT64_MAX)).ok());
  for (int64_t version : {near, huge}) {
    const core::TrajectoryChunk chunk = ValidChunk(shape, version);  // the message borrows it
    mixture_msg_Trajectory t;
    dds::ToMessage(chunk, 4242, version, shape, &t);
    ASSERT_TRUE(forged_chunks.Write(t).ok());
  }
  ASSERT_TRUE(forged_control.WaitForAcks(DDS_SECS(30)).ok());
  ASSERT_TRUE(forged_chunks.WaitForAcks(DDS_SECS(30)).ok());

  // Refused and counted (a foreign sample is refused at the pinned writer's next sample, or
  // after the 10 s hold); the roles go on with the learner's weights.
  double max_actor_version = 0, max_evaluated = 0;
  ASSERT_TRUE(metrics.WaitFor(60, [&] {
    max_actor_version = std::max(max_actor_version, get("actor/0", "policy_version"));
    max_evaluated = std::max(max_evaluated, get("eval/0", "evaluated_version"));
    return get("actor/0", "refused_weights") >= 2 && get("eval/0", "refused_weights") >= 2 &&
           get("replay/0", "refused_weights") >= 2 && get("replay/0", "refused_chunks") >= 2 &&
           get("actor/0", "refused_control") >= 1 && get("eval/0", "refused_control") >= 1 &&
           get("replay/0", "refused_control") >= 1 && get("learner/0", "refused_control") >= 1;
  })) << "actor " << get("actor/0", "refused_weights") << " eval " << get("eval/0", "refused_weights")
      << " replay " << get("replay/0", "refused_weights") << "/" << get("replay/0", "refused_chunks")
      << " control " << get("actor/0", "refused_control") << get("eval/0", "refused_control")
      << get("replay/0", "refused_control") << get("learner/0", "refused_control") << " replay dropped "
      << get("replay/0", "dropped_invalid") << "\n" << replay.log_text();
  EXPECT_EQ(get("replay/0", "refused_steps"), 8);
  EXPECT_TRUE(replay.running() && learner->running() && actor.running() && eval.running())
      << "the forged STOP stopped a role";
  const double at_forgery = get("learner/0", "iteration");
  ASSERT_TRUE(metrics.WaitFor(120, [&] {
    max_actor_version = std::max(max_actor_version, get("actor/0", "policy_version"));
    return get("learner/0", "iteration") >= at_forgery + 2 && get("actor/0", "policy_version") >= at_forgery + 1;
  })) << "the learner's weights are still taken\n" << actor.log_text();
  EXPECT_LT(max_actor_version, near) << "the actor installed forged weights";
  EXPECT_LT(max_evaluated, near) << "eval evaluated forged weights";
  EXPECT_NE(actor.log_text().find("refused PolicyWeights"), std::string::npos) << actor.log_text();
  {
    // No evaluated version (evals.csv's first column) is a forged one. Compared field by field:
    // a forged version's digits may well end another column's number (env_steps 107502, say).
    std::ifstream in(dir + "/evals.csv");
    std::string line;
    std::getline(in, line);  // the header
    int rows = 0;
    while (std::getline(in, line)) {
      const long long version = std::stoll(line.substr(0, line.find(',')));
      EXPECT_NE(version, near) << line;
      EXPECT_NE(version, huge) << line;
      ++rows;
    }
    EXPECT_GT(rows, 0) << "evals.csv has evaluations";
  }

  // The outsider leaves: its latched STOP goes with its writer. (While it lives, a role that
  // starts now gets the stopper's RUN and the forged STOP in no defined order and may pin the
  // outsider: a documented limit, docs/security.md.)
  forged_weights = dds::Writer<mixture_msg_PolicyWeights>();
  forged_control = dds::Writer<mixture_msg_Control>();
  forged_chunks = dds::Writer<mixture_msg_Trajectory>();
  outsider.reset();

  // kill -9 the learner; a new learner process (a new writer) resumes from the checkpoint: the
  // actor and eval take its weights once the dead writer is gone (its lease, 2 s).
  learner->Kill(SIGKILL);
  const double before_restart = get("actor/0", "policy_version");
  metrics.Forget("learner/0");
  learner_args.push_back("--resume");
  learner = std::make_unique<Process>(bin, learner_args, dir + "/learner-2.log");
  ASSERT_TRUE(metrics.WaitFor(180, [&] {
    return get("learner/0", "policy_version") >= before_restart + 2 &&
           get("actor/0", "policy_version") >= before_restart + 2 &&
           get("eval/0", "evaluated_version") >= before_restart + 2;
  })) << "the restarted learner's weights were not taken: actor at " << get("actor/0", "policy_version")
      << ", learner at " << get("learner/0", "policy_version") << "\n" << learner->log_text();

  // The stopper's STOP stops every role.
  ASSERT_TRUE(control.Write(Command(mixture_msg_COMMAND_STOP, dds::NowNs())).ok());
  EXPECT_EQ(learner->Wait(60), 0) << learner->log_text();
  EXPECT_EQ(replay.Wait(30), 0) << replay.log_text();
  EXPECT_EQ(actor.Wait(30), 0) << actor.log_text();
  EXPECT_EQ(eval.Wait(60), 0) << eval.log_text();
}


// Forged Metrics (issue 30 §1): an outsider in the run's partition claims the learner is done
// at iteration 999 and eval scored it, and names a new source with every sample. `train`
// refuses them all (they are not its children's writers), counts them, and the run goes on to
// its last iteration; summary.json is the learner's own.
TEST(Defence, ForgedMetricsNeitherEndTheRunNorFakeItsSummary) {
  testing::UseLoopbackProfile();
  const std::string dir = testing::TempDir("forged-metrics");
  const std::string run = testing::UniqueRunId("forged");
  const int iterations = 40;
  Process train(MIXTURE_BIN,
                {"train", "--config", MIXTURE_SOURCE_DIR "/configs/fast_pp_easy.pbtxt", "--iterations",
                 std::to_string(iterations), "--actors", "1", "--out", dir + "/run", "--run-id", run},
                dir + "/train.log");
  auto outsider = *dds::Participant::Create(-1, dds::RunPartition(run));
  MetricsWatch metrics(*outsider);
  auto writer = *dds::Writer<mixture_msg_Metrics>::Create(*outsider);
  ASSERT_TRUE(writer.WaitForReaders(1, DDS_SECS(60)).ok()) << "train's Metrics reader" << train.log_text();
  dds::MetricsMessage learner("learner", "0"), eval("eval", "0");
  learner.Set("iteration", 999).Set("iterations", iterations).Set("done", 1).Set("policy_version", 0)
      .Set("env_steps", 1).Set("wall_seconds", 1);
  eval.Set("evaluated_version", 999).Set("eval_steps_to_win", 1).Set("best_steps_to_win", 1);
  int sent = 0, rc = -1;
  while (rc == -1 && sent < 3000) {
    ASSERT_TRUE(writer.Write(learner.Build(999)).ok());
    ASSERT_TRUE(writer.Write(eval.Build(999)).ok());
    dds::MetricsMessage stranger("actor", std::to_string(1000 + sent));  // a new source each time
    stranger.Set("chunks", 1);
    ASSERT_TRUE(writer.Write(stranger.Build(1)).ok());
    ++sent;
    rc = train.Wait(0.05);  // -1 while it runs
  }
  ASSERT_EQ(rc, 0) << train.log_text();
  ASSERT_GT(sent, 20) << "the run ended before the forgery could act";
  const std::string summary = testing::Slurp(dir + "/run/summary.json");
  EXPECT_NE(summary.find("\"iterations\": " + std::to_string(iterations) + ","), std::string::npos) << summary;
  EXPECT_EQ(summary.find("999"), std::string::npos) << summary;
  const std::string log = train.log_text();
  EXPECT_NE(log.find("refused a Metrics sample for '"), std::string::npos) << log;
  EXPECT_NE(log.find("Metrics samples of writers that are not this run's children"), std::string::npos) << log;
  EXPECT_NE(log.find("it   40/40"), std::string::npos) << "the progress reached the last iteration\n" << log;
  EXPECT_EQ(log.find("it  999"), std::string::npos) << log;
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace mixture
