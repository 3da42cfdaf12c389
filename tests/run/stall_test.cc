// A child of `mixture train` that stops making progress while its process exists is reported
// (issue 15 §3): StallWatch on its own with a made-up clock, then a real run whose replay is
// frozen with SIGSTOP and thawed with SIGCONT.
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

TEST(Stall, TrainReportsAFrozenReplayWithinSeconds) {
  testing::UseLoopbackProfile();
  const std::string dir = testing::TempDir("stall");
  const std::string run = testing::UniqueRunId("stall");
  testing::Process train(MIXTURE_BIN,
                         {"train", "--preset", "pp_easy", "--method", "mixture", "--iterations",
                          "1000", "--actors", "1", "--out", dir + "/run", "--run-id", run},
                         dir + "/train.log");
  {
    auto participant = *dds::Participant::Create(-1, dds::RunPartition(run));
    testing::MetricsWatch metrics(*participant);
    ASSERT_TRUE(metrics.WaitFor(60, [&] { return metrics.Get("learner/0", "iteration") >= 1; }))
        << train.log_text();
  }
  const pid_t replay = testing::RoleChild(train.pid(), "replay");
  ASSERT_GT(replay, 0) << train.log_text();
  ASSERT_EQ(kill(replay, SIGSTOP), 0);
  const auto frozen = Clock::now();
  const bool reported = WaitForLog(train, "replay has sent nothing for 1", 25);
  const double after = std::chrono::duration<double>(Clock::now() - frozen).count();
  kill(replay, SIGCONT);
  ASSERT_TRUE(reported) << train.log_text();
  EXPECT_LT(after, 15) << "reported " << after << " s after the freeze";
  EXPECT_NE(train.log_text().find("(process " + std::to_string(replay) + " is stopped)"),
            std::string::npos)
      << train.log_text();
  EXPECT_TRUE(WaitForLog(train, "replay is sending again after", 15)) << train.log_text();
  kill(train.pid(), SIGINT);
  EXPECT_NE(train.Wait(90), -1) << "train did not stop";
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace mixture
