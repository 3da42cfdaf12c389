// A child of `mixture train` that stops making progress while its process exists is reported
// (issue 15 §3): StallWatch on its own with a made-up clock, then a real run whose replay is
// frozen with SIGSTOP and thawed with SIGCONT.
#include <gtest/gtest.h>

#include <dirent.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "run/stall_watch.h"
#include "tests/common/dds/dds_test_util.h"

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

std::string Slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// The child of `parent` whose command line is `mixture replay ...`; -1 when there is none.
pid_t ReplayChildOf(pid_t parent) {
  DIR* proc = opendir("/proc");
  pid_t found = -1;
  while (dirent* e = proc ? readdir(proc) : nullptr) {
    const pid_t pid = static_cast<pid_t>(std::atoi(e->d_name));
    if (pid <= 0) continue;
    const std::string stat = Slurp("/proc/" + std::to_string(pid) + "/stat");
    const size_t paren = stat.rfind(')');
    if (paren == std::string::npos) continue;
    std::istringstream rest(stat.substr(paren + 2));
    char state;
    pid_t ppid = 0;
    rest >> state >> ppid;
    std::string cmdline = Slurp("/proc/" + std::to_string(pid) + "/cmdline");
    for (char& c : cmdline) c = c == '\0' ? ' ' : c;
    if (ppid == parent && cmdline.find(" replay --run-id ") != std::string::npos) found = pid;
  }
  if (proc) closedir(proc);
  return found;
}

// Waits up to `seconds_left` for `text` in the process's log.
bool WaitForLog(const testing::Process& p, const std::string& text, double seconds_left) {
  const auto deadline = Clock::now() + std::chrono::duration<double>(seconds_left);
  while (p.log_text().find(text) == std::string::npos) {
    if (Clock::now() > deadline) return false;
    std::this_thread::sleep_for(milliseconds(200));
  }
  return true;
}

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
  const pid_t replay = ReplayChildOf(train.pid());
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
