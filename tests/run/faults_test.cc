// Faults of a distributed run (issue 15 §4): RestartPolicy on its own with a made-up clock; a
// real `mixture train` whose actor, replay, eval and learner are each killed with SIGKILL in
// turn and which still finishes with exit 0, every file intact and versions monotonic; a
// killed orchestrator whose children exit and whose run `train --resume` finishes; a replay
// flooded by unpaced actors whose memory stays bounded.
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <thread>

#include "checkpoint.pb.h"
#include "common/csv.h"
#include "common/file_util.h"
#include "common/text_proto.h"
#include "run/restart_policy.h"
#include "tests/common/dds/dds_test_util.h"
#include "tests/common/proc_util.h"

namespace mixture {
namespace {

using Clock = std::chrono::steady_clock;
using std::chrono::seconds;

TEST(RestartPolicy, BoundedPerChildWithDoublingBackOffInAWindow) {
  run::RestartPolicy policy(3, 600);
  const Clock::time_point t0{};
  for (int i = 0; i < 3; ++i) {
    const auto d = policy.OnDeath("replay", t0 + seconds(10 * i));
    EXPECT_TRUE(d.restart);
    EXPECT_EQ(d.count, i + 1);
    EXPECT_EQ(d.max, 3);
    EXPECT_EQ(d.delay_seconds, 1 << i);  // 1, 2, 4 s
  }
  EXPECT_FALSE(policy.OnDeath("replay", t0 + seconds(30)).restart) << "the bound is spent";
  const auto other = policy.OnDeath("actor-1", t0 + seconds(30));  // its own count
  EXPECT_TRUE(other.restart);
  EXPECT_EQ(other.delay_seconds, 1);
  // 600 s after the first restart it leaves the window: one more is allowed, at 4 s (two left).
  const auto later = policy.OnDeath("replay", t0 + seconds(600));
  EXPECT_TRUE(later.restart);
  EXPECT_EQ(later.count, 3);
  EXPECT_EQ(later.delay_seconds, 4);
  EXPECT_EQ(policy.total(), 5);
  EXPECT_FALSE(run::RestartPolicy(0).OnDeath("eval", t0).restart) << "0: no restarts";
}

using testing::Alive;
using testing::ChildrenOf;
using testing::RoleChild;
using testing::Slurp;
using testing::WaitForLog;

// metrics.csv: a header and `iterations` rows of as many cells, iterations 1, 2, ... in order.
void ExpectMetricsCsvIntact(const std::string& path, int iterations) {
  std::istringstream in(Slurp(path));
  std::string line;
  ASSERT_TRUE(std::getline(in, line)) << path;
  const size_t cells = SplitCsvLine(line).size();
  EXPECT_EQ(SplitCsvLine(line)[0], "iteration") << line;
  int64_t expect = 1;
  while (std::getline(in, line)) {
    const auto row = SplitCsvLine(line);
    ASSERT_EQ(row.size(), cells) << path << ": " << line;
    EXPECT_EQ(std::stoll(row[0]), expect) << path << ": " << line;
    ++expect;
  }
  EXPECT_EQ(expect - 1, iterations) << path;
}

// evals.csv: the header, then rows whose versions strictly increase; returns the row count.
int ExpectEvalsCsvIntact(const std::string& path) {
  std::istringstream in(Slurp(path));
  std::string line;
  EXPECT_TRUE(std::getline(in, line)) << path;
  const size_t cells = SplitCsvLine(line).size();
  int64_t last = -1;
  int rows = 0;
  while (std::getline(in, line)) {
    const auto row = SplitCsvLine(line);
    EXPECT_EQ(row.size(), cells) << path << ": " << line;
    const int64_t version = std::stoll(row[0]);
    EXPECT_GT(version, last) << path << ": versions must increase: " << line;
    last = version;
    ++rows;
  }
  return rows;
}

// RUN/state: the manifest parses and every file it lists has its size and CRC-32.
void ExpectStateIntact(const std::string& state, int iteration) {
  proto::CheckpointManifest m;
  ASSERT_TRUE(LoadTextProto(state + "/manifest.pbtxt", &m).ok()) << state;
  EXPECT_EQ(m.iteration(), iteration);
  EXPECT_EQ(m.policy_version(), iteration);
  ASSERT_GT(m.files_size(), 0);
  for (const auto& f : m.files()) {
    auto bytes = ReadFile(state + "/" + f.name());
    ASSERT_TRUE(bytes.ok()) << f.name();
    EXPECT_EQ(bytes->size(), f.size()) << f.name();
    EXPECT_EQ(Crc32(bytes->data(), bytes->size()), f.crc32()) << f.name();
  }
  EXPECT_FALSE(std::filesystem::exists(state + ".tmp"));
}

constexpr int kDomain = 161;  // this test's own DDS domain

std::vector<std::string> TrainArgs(const std::string& out, const std::string& run, int iterations) {
  return {"train", "--preset", "pp_easy", "--method", "mixture", "--iterations", std::to_string(iterations),
          "--actors", "2", "--out", out, "--run-id", run, "--domain", std::to_string(kDomain)};
}

TEST(Faults, EveryRoleKilledMidRunTheRunStillFinishes) {
  testing::UseLoopbackProfile();
  const std::string dir = testing::TempDir("faults_roles");
  const std::string run = testing::UniqueRunId("faults");
  const int iterations = 24;
  testing::Process train(MIXTURE_BIN, TrainArgs(dir + "/run", run, iterations), dir + "/train.log");
  auto participant = *dds::Participant::Create(kDomain, dds::RunPartition(run));
  testing::MetricsWatch metrics(*participant);
  std::vector<double> versions;  // the learner's, as published (restarts included)
  auto iteration = [&] {
    const double v = metrics.Get("learner/0", "policy_version");
    if (v >= 0 && (versions.empty() || versions.back() != v)) versions.push_back(v);
    return metrics.Get("learner/0", "iteration");
  };
  // kill -9 each role in turn, each after two more iterations, and wait for train's line.
  const std::vector<std::pair<std::string, std::string>> victims = {
      {"actor", "--id 0 "}, {"replay", ""}, {"eval", ""}, {"learner", ""}};
  double at = 2;
  for (const auto& [role, also] : victims) {
    ASSERT_TRUE(metrics.WaitFor(120, [&] { return iteration() >= at; }))
        << role << ": no iteration " << at << "\n" << train.log_text();
    const pid_t pid = RoleChild(train.pid(), role, also);
    ASSERT_GT(pid, 0) << role << "\n" << train.log_text();
    ASSERT_EQ(kill(pid, SIGKILL), 0) << role;
    const std::string name = role == "actor" ? "actor-0" : role;
    EXPECT_TRUE(WaitForLog(train, "train: " + name + " died (signal 9), restarted (1/5)", 30))
        << train.log_text();
    at = iteration() + 2;
    if (role == "learner") metrics.Forget("learner/0");
  }
  const int rc = train.Wait(300);
  ASSERT_EQ(rc, 0) << train.log_text();
  for (size_t i = 1; i < versions.size(); ++i) {
    EXPECT_GE(versions[i], versions[i - 1]) << "the learner's versions went down";
  }
  EXPECT_NE(Slurp(dir + "/run/logs/learner.log").find("resumed at iteration"), std::string::npos);
  const std::string summary = Slurp(dir + "/run/summary.json");
  EXPECT_NE(summary.find("\"iterations\": " + std::to_string(iterations)), std::string::npos) << summary;
  ExpectMetricsCsvIntact(dir + "/run/metrics.csv", iterations);
  EXPECT_GE(ExpectEvalsCsvIntact(dir + "/run/evals.csv"), 2);
  ExpectStateIntact(dir + "/run/state", iterations);
  EXPECT_TRUE(std::filesystem::exists(dir + "/run/best/weights.bin"));
  std::filesystem::remove_all(dir);
}

TEST(Faults, AKilledOrchestratorTakesItsChildrenAlongAndResumeFinishes) {
  testing::UseLoopbackProfile();
  const std::string dir = testing::TempDir("faults_orch");
  const std::string run = testing::UniqueRunId("orch");
  const int iterations = 8;
  auto train = std::make_unique<testing::Process>(MIXTURE_BIN, TrainArgs(dir + "/run", run, iterations),
                                                  dir + "/train.log");
  {
    auto participant = *dds::Participant::Create(kDomain, dds::RunPartition(run));
    testing::MetricsWatch metrics(*participant);
    ASSERT_TRUE(metrics.WaitFor(120, [&] { return metrics.Get("learner/0", "iteration") >= 2; }))
        << train->log_text();
  }
  const auto children = ChildrenOf(train->pid());
  ASSERT_EQ(children.size(), 5u) << "replay, learner, 2 actors, eval";
  train->Kill(SIGKILL);
  // PR_SET_PDEATHSIG: every child gets SIGTERM and exits (the learner checkpoints first).
  const auto deadline = Clock::now() + seconds(60);
  for (const auto& [pid, cmd] : children) {
    while (Alive(pid) && Clock::now() < deadline) std::this_thread::sleep_for(std::chrono::milliseconds(100));
    EXPECT_FALSE(Alive(pid)) << "left running: " << cmd;
  }
  testing::Process resume(MIXTURE_BIN, {"train", "--resume", dir + "/run", "--run-id", run + "-2", "--domain",
                                        std::to_string(kDomain)},
                          dir + "/resume.log");
  ASSERT_EQ(resume.Wait(300), 0) << resume.log_text();
  ExpectMetricsCsvIntact(dir + "/run/metrics.csv", iterations);
  ExpectEvalsCsvIntact(dir + "/run/evals.csv");
  ExpectStateIntact(dir + "/run/state", iterations);
  EXPECT_TRUE(std::filesystem::exists(dir + "/run/summary.json"));
  std::filesystem::remove_all(dir);
}

// VmRSS of `pid` in KiB (0 when unreadable).
int64_t RssKib(pid_t pid) {
  std::istringstream in(Slurp("/proc/" + std::to_string(pid) + "/status"));
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("VmRSS:", 0) == 0) return std::atoll(line.c_str() + 6);
  }
  return 0;
}

// Four actors that never wait for new weights flood one replay for ~20 s: the replay throttles
// (millions of team steps validated and discarded), its online table stays within
// --capacity-steps and its RSS within 32 MiB of what it was after the learner's second
// iteration; every process lives. (deploy/flood.sh measures eight for docs/benchmarks.md.)
TEST(Faults, AFloodedReplayStaysWithinItsMemoryBounds) {
  testing::UseLoopbackProfile();
  const std::string dir = testing::TempDir("faults_flood");
  const std::string run = testing::UniqueRunId("flood");
  const std::string bin = MIXTURE_BIN;
  const std::vector<std::string> address = {"--run-id", run, "--domain", std::to_string(kDomain)};
  auto with_address = [&](std::vector<std::string> args) {
    args.insert(args.begin() + 1, address.begin(), address.end());
    return args;
  };
  testing::Process prepare(bin, with_address({"train", "--prepare", "--out", dir + "/run", "--preset", "pp_easy",
                                              "--method", "mixture", "--iterations", "1000", "--quiet"}),
                           dir + "/prepare.log");
  ASSERT_EQ(prepare.Wait(120), 0) << prepare.log_text();
  const std::string cfg = dir + "/run/config.pbtxt";
  testing::Process replay(bin, with_address({"replay", "--config", cfg, "--demos", dir + "/run/demos.demo"}),
                          dir + "/replay.log");
  testing::Process learner(bin, with_address({"learner", "--dir", dir + "/run"}), dir + "/learner.log");
  std::vector<std::unique_ptr<testing::Process>> actors;
  for (int i = 0; i < 4; ++i) {
    actors.push_back(std::make_unique<testing::Process>(
        bin, with_address({"actor", "--config", cfg, "--id", std::to_string(i), "--envs", "4",
                           "--steps-per-version", "1000000000"}),
        dir + "/actor-" + std::to_string(i) + ".log"));
  }
  auto participant = *dds::Participant::Create(kDomain, dds::RunPartition(run));
  testing::MetricsWatch metrics(*participant);
  ASSERT_TRUE(metrics.WaitFor(120, [&] { return metrics.Get("learner/0", "iteration") >= 2; }))
      << learner.log_text() << replay.log_text();
  const int64_t warm = RssKib(replay.pid());
  const double throttled = metrics.Get("replay/0", "throttled_steps");
  int64_t most = warm;
  const auto end = Clock::now() + seconds(20);
  while (Clock::now() < end) {
    most = std::max(most, RssKib(replay.pid()));
    EXPECT_LE(metrics.Get("replay/0", "online_steps"), 4 * 4096) << "--capacity-steps, 4 x rollout_steps";
    metrics.WaitFor(0.5, [] { return false; });
  }
  EXPECT_GT(metrics.Get("replay/0", "throttled_steps") - throttled, 500000) << "not a flood";
  EXPECT_LT(most - warm, 32 * 1024) << "replay RSS grew from " << warm << " KiB to " << most << " KiB";
  for (const auto& a : actors) EXPECT_EQ(a->Wait(0), -1) << "an actor exited: " << a->log_text();
  EXPECT_EQ(replay.Wait(0), -1) << replay.log_text();
  EXPECT_EQ(learner.Wait(0), -1) << learner.log_text();
  // Stop every process before the directory goes (the learner may be writing state.tmp/).
  std::vector<testing::Process*> all = {&replay, &learner};
  for (const auto& a : actors) all.push_back(a.get());
  for (testing::Process* p : all) p->Kill(SIGKILL);
  for (testing::Process* p : all) p->Wait(30);
  std::error_code ec;
  std::filesystem::remove_all(dir, ec);
}

}  // namespace
}  // namespace mixture
