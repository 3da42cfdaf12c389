// A child of `mixture train` that stops making progress while its process exists is reported
// and, once frozen, killed and restarted (issue 30 §4): StallWatch on its own with a made-up
// clock, then a real run whose learner, replay and actor are frozen with SIGSTOP in turn.
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "run/stall_watch.h"
#include "tests/common/dds/dds_test_util.h"
#include "tests/common/proc_util.h"

namespace mixture {
namespace {

using Clock = run::StallWatch::Clock;
using std::chrono::milliseconds;
using std::chrono::seconds;

TEST(StallWatch, ReportsASilentSourceOnceAndItsReturn) {
  run::StallWatch watch;
  const Clock::time_point t0{};
  watch.Watch("replay/0", "replay", 10, t0);
  watch.Watch("eval/0", "eval", 120, t0);
  EXPECT_TRUE(watch.Check(t0 + seconds(9)).empty());
  watch.Heard("replay/0", t0 + seconds(9));
  watch.Heard("learner/0", t0 + seconds(9));  // not watched: ignored
  EXPECT_TRUE(watch.Check(t0 + seconds(18)).empty());
  auto events = watch.Check(t0 + seconds(19) + milliseconds(200));
  ASSERT_EQ(events.size(), 1u);
  EXPECT_EQ(events[0].name, "replay");
  EXPECT_TRUE(events[0].silent);
  EXPECT_EQ(events[0].line, "replay has sent nothing for 10 s");
  EXPECT_TRUE(watch.Check(t0 + seconds(25)).empty());  // reported once
  EXPECT_EQ(watch.Silent(t0 + seconds(32)), "replay 23 s");
  watch.Heard("replay/0", t0 + seconds(32));
  events = watch.Check(t0 + seconds(33));
  ASSERT_EQ(events.size(), 1u);
  EXPECT_FALSE(events[0].silent);
  EXPECT_EQ(events[0].line, "replay is sending again after 23 s");
  EXPECT_EQ(watch.Silent(t0 + seconds(33)), "");
  events = watch.Check(t0 + seconds(121));  // eval's own limit; replay silent again
  ASSERT_EQ(events.size(), 2u);
  EXPECT_EQ(events[0].line, "eval has sent nothing for 121 s");
  EXPECT_EQ(events[1].line, "replay has sent nothing for 89 s");
}

using testing::WaitForLog;

// A run of `mixture train` (fast pp_easy, one actor) with a short silence limit (2 s: a frozen
// child is killed ~2 s after its 2 s DDS lease expired).
testing::Process StartTrain(const std::string& dir, const std::string& run, int iterations) {
  return testing::Process(MIXTURE_BIN,
                          {"train", "--config", MIXTURE_SOURCE_DIR "/configs/fast_pp_easy.pbtxt", "--iterations",
                           std::to_string(iterations), "--actors", "1", "--silence-seconds", "2", "--out",
                           dir + "/run", "--run-id", run},
                          dir + "/train.log");
}

// Freezes child `role` of `train` with SIGSTOP and waits until train killed and restarted it.
void FreezeAndExpectRestart(testing::Process& train, const std::string& role, const std::string& name, int nth) {
  SCOPED_TRACE(name);
  const pid_t pid = testing::RoleChild(train.pid(), role);
  ASSERT_GT(pid, 0) << train.log_text();
  ASSERT_EQ(kill(pid, SIGSTOP), 0);
  const auto frozen = Clock::now();
  ASSERT_TRUE(WaitForLog(train, name + " stalled and was killed (signal 9), restarted (" + std::to_string(nth), 60))
      << train.log_text();
  const double after = std::chrono::duration<double>(Clock::now() - frozen).count();
  EXPECT_LT(after, 30) << name << " restarted " << after << " s after the freeze";
  EXPECT_NE(train.log_text().find(name + " has sent nothing for"), std::string::npos) << train.log_text();
  EXPECT_FALSE(testing::Alive(pid)) << "the frozen process was not killed";
}

TEST(Stall, AFrozenLearnerReplayAndActorAreEachKilledAndRestartedAndTheRunFinishes) {
  testing::UseLoopbackProfile();
  const std::string dir = testing::TempDir("stall");
  const std::string run = testing::UniqueRunId("stall");
  const int iterations = 120;  // the three freezes are over by iteration ~40, also under load
  testing::Process train = StartTrain(dir, run, iterations);
  auto participant = *dds::Participant::Create(-1, dds::RunPartition(run));
  testing::MetricsWatch metrics(*participant);
  auto iteration = [&] { return metrics.Get("learner/0", "iteration"); };
  ASSERT_TRUE(metrics.WaitFor(90, [&] { return iteration() >= 12; })) << train.log_text();
  FreezeAndExpectRestart(train, "learner", "learner", 1);
  metrics.Forget("learner/0");
  ASSERT_TRUE(metrics.WaitFor(90, [&] { return iteration() >= 14; })) << "the resumed learner" << train.log_text();
  FreezeAndExpectRestart(train, "replay", "replay", 1);
  const double at = iteration();
  ASSERT_TRUE(metrics.WaitFor(90, [&] { return iteration() >= at + 3; })) << train.log_text();
  FreezeAndExpectRestart(train, "actor", "actor-0", 1);
  ASSERT_EQ(train.Wait(600), 0) << train.log_text();
  const std::string summary = testing::Slurp(dir + "/run/summary.json");
  EXPECT_NE(summary.find("\"iterations\": " + std::to_string(iterations)), std::string::npos) << summary;
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace mixture
