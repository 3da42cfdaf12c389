// The orchestrator's gate and watch on their own (run/metrics_gate.h, run/stall_watch.h): a
// Metrics sample is believed only from the writer a child announced and only for that child's
// source; a restart forgets the old writer; strangers are refused, counted and never grow the
// state. A silent child is killed once its DDS writer is gone or its kill limit passed.
#include <gtest/gtest.h>

#include <filesystem>
#include <map>

#include "common/file_util.h"
#include "run/metrics_gate.h"
#include "run/stall_watch.h"
#include "tests/common/dds/dds_test_util.h"

namespace mixture {
namespace {

using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;
using std::chrono::seconds;

TEST(MetricsGate, BelievesOnlyTheAnnouncedWriterForItsOwnSource) {
  const std::string dir = testing::TempDir("gate");
  run::MetricsGate gate(dir);
  gate.Expect("learner", "learner/0");
  gate.Expect("actor-1", "actor/1");
  std::map<uint64_t, std::string> guids = {{10, "aa01"}, {11, "bb02"}, {99, "ff99"}};
  int lookups = 0;
  auto guid_of = [&](uint64_t h) { ++lookups; return guids[h]; };
  const Clock::time_point t0{};
  // Before the announcement nothing is believed, not even the child's own writer.
  EXPECT_FALSE(gate.Admit(10, "learner/0", guid_of, t0));
  ASSERT_TRUE(WriteFileAtomically(run::MetricsGate::GuidFile(dir, "learner"), "aa01\n").ok());
  ASSERT_TRUE(WriteFileAtomically(run::MetricsGate::GuidFile(dir, "actor-1"), "bb02\n").ok());
  EXPECT_FALSE(gate.Admit(10, "learner/0", guid_of, t0 + milliseconds(500))) << "looked up at most once a second";
  EXPECT_TRUE(gate.Admit(10, "learner/0", guid_of, t0 + seconds(2)));
  EXPECT_TRUE(gate.Admit(11, "actor/1", guid_of, t0 + seconds(2)));
  // The actor speaks for the learner: refused; a stranger too, whatever it claims.
  EXPECT_FALSE(gate.Admit(11, "learner/0", guid_of, t0 + seconds(2)));
  EXPECT_FALSE(gate.Admit(99, "learner/0", guid_of, t0 + seconds(2)));
  EXPECT_FALSE(gate.Admit(99, "eval/0", guid_of, t0 + seconds(2)));
  EXPECT_EQ(gate.refused(), 5);
  const int before = lookups;
  for (int i = 0; i < 100; ++i) EXPECT_FALSE(gate.Admit(99, "learner/0", guid_of, t0 + seconds(2)));
  EXPECT_EQ(lookups, before) << "a refused writer is not looked up again within a second";
  EXPECT_EQ(gate.Writers("learner/0"), std::vector<uint64_t>{10});
  // The learner restarts: its old writer is forgotten, the new one believed once announced.
  gate.Expect("learner", "learner/0");
  EXPECT_FALSE(std::filesystem::exists(run::MetricsGate::GuidFile(dir, "learner")));
  EXPECT_TRUE(gate.Writers("learner/0").empty());
  guids[12] = "cc03";
  ASSERT_TRUE(WriteFileAtomically(run::MetricsGate::GuidFile(dir, "learner"), "cc03\n").ok());
  EXPECT_TRUE(gate.Admit(12, "learner/0", guid_of, t0 + seconds(3)));
  EXPECT_FALSE(gate.Admit(10, "learner/0", guid_of, t0 + seconds(3))) << "the dead learner's writer";
}

TEST(MetricsGate, StrangersNamingNewSourcesDoNotGrowIt) {
  const std::string dir = testing::TempDir("gate-flood");
  run::MetricsGate gate(dir);
  gate.Expect("replay", "replay/0");
  auto guid_of = [](uint64_t h) { return "x" + std::to_string(h); };
  const Clock::time_point t0{};
  for (uint64_t h = 1; h <= 3 * run::MetricsGate::kMaxUnknownWriters; ++h) {
    EXPECT_FALSE(gate.Admit(h, "actor/" + std::to_string(h), guid_of, t0));
  }
  EXPECT_EQ(gate.refused(), static_cast<int64_t>(3 * run::MetricsGate::kMaxUnknownWriters));
  EXPECT_EQ(gate.refused_sources().size(), run::MetricsGate::kMaxRefusedSources);
  EXPECT_TRUE(gate.Writers("replay/0").empty());
}

TEST(StallWatch, KillsAFrozenChildOnceItsWriterIsGoneAndABusyOneOnlyAtItsKillLimit) {
  run::StallWatch watch;
  const Clock::time_point t0{};
  watch.Watch("learner/0", "learner", {60, 10, 60}, t0);
  watch.Watch("eval/0", "eval", {120, 10, 0}, t0);
  watch.Watch("replay/0", "replay", {10, 10, 30}, t0);
  watch.Heard("replay/0", t0 + seconds(5));
  // 12 s: learner and eval silent but matched (busy): nothing; replay 7 s: nothing.
  EXPECT_TRUE(watch.Check(t0 + seconds(12)).empty());
  // The learner is frozen (its lease expired): killed, once.
  watch.SetMatched("learner/0", false);
  auto events = watch.Check(t0 + seconds(13));
  ASSERT_EQ(events.size(), 1u);
  EXPECT_TRUE(events[0].kill);
  EXPECT_EQ(events[0].name, "learner");
  EXPECT_EQ(events[0].line, "learner has sent nothing for 13 s (its DDS participant's lease expired): killed, to be restarted");
  EXPECT_TRUE(watch.Check(t0 + seconds(14)).empty());
  // The replay's loop stopped turning while DDS still has it: reported at 10 s, killed at 30 s.
  events = watch.Check(t0 + seconds(16));
  ASSERT_EQ(events.size(), 1u);
  EXPECT_FALSE(events[0].kill);
  events = watch.Check(t0 + seconds(35));
  ASSERT_EQ(events.size(), 1u);
  EXPECT_TRUE(events[0].kill);
  EXPECT_EQ(events[0].line, "replay has sent nothing for 30 s (its limit is 30 s): killed, to be restarted");
  // Eval evaluating for minutes, matched: reported at 120 s, never killed.
  // (The killed learner is reported too: it stays watched until its exit is seen.)
  events = watch.Check(t0 + seconds(121));
  ASSERT_EQ(events.size(), 2u);
  EXPECT_EQ(events[0].name, "eval");
  EXPECT_FALSE(events[0].kill);
  EXPECT_FALSE(events[1].kill);
  watch.Unwatch("learner/0");  // its exit
  EXPECT_TRUE(watch.Check(t0 + seconds(1000)).empty());
  // A restarted child is watched afresh.
  watch.Watch("learner/0", "learner", {60, 10, 60}, t0 + seconds(1000));
  EXPECT_TRUE(watch.Check(t0 + seconds(1005)).empty());
  watch.SetLimits("learner/0", 90, 90);  // its longest iteration grew
  EXPECT_TRUE(watch.Check(t0 + seconds(1070)).size() == 0);
  events = watch.Check(t0 + seconds(1091));
  ASSERT_EQ(events.size(), 2u);
  EXPECT_FALSE(events[0].kill);
  EXPECT_TRUE(events[1].kill);
}

}  // namespace
}  // namespace mixture
