// RecordSession without a browser: the game's rules, the file it writes, and its refusals.
#include "ui/record_session.h"

#include <chrono>
#include <filesystem>
#include <set>
#include <stdexcept>
#include <thread>

#include <gtest/gtest.h>

#include "common/file_util.h"
#include "common/rng.h"
#include "envs/demos/demo_gen.h"
#include "envs/demos/demo_io.h"
#include "envs/heuristics/heuristic.h"

namespace mixture::ui {
namespace {

std::string TempPath(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("mixture_record_test_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  return (dir / name).string();
}

std::shared_ptr<const core::EnvSpec> Spec(const std::string& preset) {
  auto spec = core::MakeEnvSpec(preset);
  EXPECT_TRUE(spec.ok());
  return *spec;
}

// Options for a fresh output file `name` (removed first).
RecordOptions Fresh(std::shared_ptr<const core::EnvSpec> spec, const std::string& name,
                    int episodes = 0, uint64_t seed = 0) {
  RecordOptions o;
  o.spec = std::move(spec);
  o.out = TempPath(name);
  std::filesystem::remove(o.out);
  o.episodes = episodes;
  o.seed = seed;
  return o;
}

std::unique_ptr<RecordSession> MakeSession(RecordOptions o) {
  auto s = RecordSession::Create(std::move(o));
  EXPECT_TRUE(s.ok()) << s.status().message();
  return s.ok() ? std::move(*s) : nullptr;
}

Reply Act(RecordSession& s, int robot, int action) {
  return s.Post("action", {{"robot", robot}, {"action", action}});
}

// Plays `episode`'s actions robot by robot, as a person would.
void PlayRound(RecordSession& s, const proto::DemoEpisode& episode, int n) {
  ASSERT_EQ(s.Post("start", nlohmann::json::object()).status, 200);
  for (int t = 0; t < episode.length(); ++t) {
    for (int i = n - 1; i >= 0; --i) {  // any order
      ASSERT_EQ(Act(s, i, episode.actions(t * n + i)).status, 200) << "step " << t;
    }
  }
  ASSERT_EQ(s.State()["status"], "round_over");
}

class RecordHeuristic : public ::testing::TestWithParam<std::string> {};

TEST_P(RecordHeuristic, RoundsPlayedWithTheExpertsActionsEqualItsEpisodes) {
  auto spec = Spec(GetParam());
  const uint64_t seed = 7;
  auto expert = envs::GenerateDemos(spec, 60, seed);
  ASSERT_TRUE(expert.ok());
  const int rounds = std::min<int>(4, static_cast<int>(expert->size()));
  RecordOptions o = Fresh(spec, GetParam() + ".demo", rounds, seed);
  auto s = MakeSession(o);
  const int n = spec->num_agents();
  for (int k = 0; k < rounds; ++k) {
    PlayRound(*s, (*expert)[k], n);
    ASSERT_EQ(s->Post("next", nlohmann::json::object()).status, 200);
  }
  EXPECT_EQ(s->State()["status"], "finished");
  auto file = envs::ReadDemoFile(o.out, spec.get());
  ASSERT_TRUE(file.ok()) << file.status().message();
  EXPECT_EQ(file->header.source(), proto::DEMO_SOURCE_HUMAN);
  ASSERT_EQ(static_cast<int>(file->episodes.size()), rounds);
  for (int k = 0; k < rounds; ++k) {
    const auto& got = file->episodes[k];
    const auto& want = (*expert)[k];
    EXPECT_EQ(got.length(), want.length());
    EXPECT_EQ(got.won(), want.won());
    EXPECT_EQ(std::vector<int>(got.actions().begin(), got.actions().end()),
              std::vector<int>(want.actions().begin(), want.actions().end()));
    EXPECT_EQ(std::vector<float>(got.obs().begin(), got.obs().end()),
              std::vector<float>(want.obs().begin(), want.obs().end()));
    EXPECT_EQ(got.step_seconds_size(), got.length());
  }
}

INSTANTIATE_TEST_SUITE_P(Presets, RecordHeuristic,
                         ::testing::ValuesIn(core::PresetNames()));  // every preset

TEST(RecordSession, BadRequestsAreRefusedAndChangeNothing) {
  auto spec = Spec("fc_easy");
  auto expert = envs::GenerateDemos(spec, 1, 3);
  ASSERT_TRUE(expert.ok());
  RecordOptions o = Fresh(spec, "bad.demo", 2, 3);
  auto s = MakeSession(o);
  EXPECT_EQ(Act(*s, 0, 0).status, 409);  // before start
  EXPECT_EQ(s->Post("next", nlohmann::json::object()).status, 409);
  PlayRound(*s, (*expert)[0], spec->num_agents());
  const auto bytes = ReadFile(o.out);
  ASSERT_TRUE(bytes.ok());
  const int64_t version = s->State()["version"];
  EXPECT_EQ(Act(*s, 0, 0).status, 409);  // after the round ended
  EXPECT_EQ(s->Post("start", nlohmann::json::object()).status, 409);
  ASSERT_EQ(s->Post("next", nlohmann::json::object()).status, 200);
  ASSERT_EQ(s->Post("start", nlohmann::json::object()).status, 200);
  const int64_t playing = s->State()["version"];
  EXPECT_GT(playing, version);
  EXPECT_EQ(Act(*s, 99, 0).status, 400);
  EXPECT_EQ(Act(*s, -1, 0).status, 400);
  EXPECT_EQ(Act(*s, 0, 5).status, 400);   // perception robots have 5 actions
  EXPECT_EQ(Act(*s, 2, 6).status, 400);   // action robots 6
  EXPECT_EQ(s->Post("action", {{"robot", "0"}, {"action", 1}}).status, 400);
  EXPECT_EQ(s->Post("action", {{"robot", 0}}).status, 400);
  EXPECT_EQ(s->Post("action", {{"robot", 0}, {"action", 1.5}}).status, 400);
  EXPECT_EQ(s->Post("action", {{"robot", 0}, {"action", 1LL << 40}}).status, 400);
  EXPECT_EQ(s->Post("message", {{"robot", 0}, {"message", 1}}).status, 409);  // no comm
  EXPECT_EQ(s->Post("jump", nlohmann::json::object()).status, 404);
  EXPECT_EQ(s->State()["version"], playing);
  EXPECT_EQ(s->State()["step"], 0);
  EXPECT_EQ(*ReadFile(o.out), *bytes);
}

TEST(RecordSession, WithCommStoresTheChosenMessages) {
  auto spec = Spec("pp_easy");
  RecordOptions o = Fresh(spec, "comm.demo");
  o.with_comm = true;
  o.episodes = 1;
  auto s = MakeSession(o);
  ASSERT_EQ(s->Post("start", nlohmann::json::object()).status, 200);
  const int n = spec->num_agents();
  int steps = 0;
  while (s->State()["status"] == "playing") {
    for (int i = 0; i < n; ++i) {
      ASSERT_EQ(Act(*s, i, (steps + i) % 5).status, 200);
      ASSERT_EQ(s->State()["step"], steps) << "stepped before every message was chosen";
      ASSERT_EQ(s->Post("message", {{"robot", i}, {"message", (3 * steps + i) % 26}}).status, 200);
    }
    ++steps;
  }
  auto file = envs::ReadDemoFile(o.out, spec.get());
  ASSERT_TRUE(file.ok()) << file.status().message();
  ASSERT_TRUE(file->header.with_comm());
  const auto& e = file->episodes[0];
  ASSERT_EQ(e.length(), steps);
  for (int t = 0; t < steps; ++t) {
    for (int i = 0; i < n; ++i) EXPECT_EQ(e.messages(t * n + i), (3 * t + i) % 26);
  }
  EXPECT_EQ(s->Post("message", {{"robot", 0}, {"message", 26}}).status, 409);  // round over
}

TEST(RecordSession, TickModeAdvancesWithoutInput) {
  auto spec = Spec("sfc_easy");
  RecordOptions o = Fresh(spec, "tick.demo");
  o.tick_seconds = 0.05;
  o.episodes = 1;
  auto s = MakeSession(o);
  ASSERT_EQ(s->Post("start", nlohmann::json::object()).status, 200);
  ASSERT_EQ(Act(*s, 0, envs::kRight).status, 200);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (s->State()["step"] < 3 && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_GE(s->State()["step"], 3);
  // The whole round ends at the cap on its own and is written.
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (s->State()["status"] == "playing" && std::chrono::steady_clock::now() < end) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  auto file = envs::ReadDemoFile(o.out, spec.get());
  ASSERT_TRUE(file.ok()) << file.status().message();
  const auto& e = file->episodes[0];
  EXPECT_EQ(e.actions(0), envs::kRight);  // robot 0's chosen action, the rest stayed
  for (int i = 1; i < spec->num_agents(); ++i) EXPECT_EQ(e.actions(i), envs::kStay);
  for (float v : e.step_seconds()) EXPECT_GT(v, 0.02f);
}

// Polls the page's state every 20 ms for `seconds` (a visible page polls every 150 ms).
void PollFor(RecordSession& s, double seconds) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < end) {
    s.State();
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

// Issue 32 §1: a tick-mode round whose page goes away (no request: a closed tab, a lost
// connection) pauses instead of recording the absence as steps of "stay", and resumes where it
// stopped at the page's next request; the time away is stored apart from the step's seconds,
// and each robot's choice time is stored (-1 for none).
TEST(RecordSession, TickModePausesWhileThePageIsAway) {
  auto spec = Spec("pp_easy");
  RecordOptions o = Fresh(spec, "away_tick.demo");
  o.tick_seconds = 0.1;
  o.absent_seconds = 0.3;
  o.episodes = 1;
  o.with_comm = true;
  auto s = MakeSession(o);
  ASSERT_EQ(s->Post("start", nlohmann::json::object()).status, 200);
  ASSERT_EQ(Act(*s, 0, envs::kRight).status, 200);
  ASSERT_EQ(s->Post("message", {{"robot", 1}, {"message", 3}}).status, 200);
  PollFor(*s, 0.5);
  const int before = s->State()["step"];
  ASSERT_GE(before, 2);
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));  // the tab is closed
  const nlohmann::json back = s->State();
  const int after = back["step"];
  EXPECT_LE(after - before, 4) << "at most the absence window's ticks (0.3 s / 0.1 s) pass before it pauses";
  EXPECT_GE(back["away_seconds"].get<double>(), 1.0);
  EXPECT_EQ(back["pauses"], 1);
  EXPECT_EQ(back["status"], "playing");
  PollFor(*s, 0.3);
  EXPECT_GT(s->State()["step"].get<int>(), after) << "it resumes";
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (s->State()["status"] == "playing" && std::chrono::steady_clock::now() < end) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  auto file = envs::ReadDemoFile(o.out, spec.get());
  ASSERT_TRUE(file.ok()) << file.status().message();
  const auto& e = file->episodes[0];
  const int n = spec->num_agents();
  ASSERT_EQ(e.away_seconds_size(), e.length());
  ASSERT_EQ(e.choice_seconds_size(), e.length() * n);
  double away = 0;
  for (int t = 0; t < e.length(); ++t) {
    away += e.away_seconds(t);
    EXPECT_LT(e.step_seconds(t), 0.45) << "step " << t << ": the time away is not the step's";
  }
  EXPECT_GE(away, 1.0);
  EXPECT_GE(e.choice_seconds(0), 0.0f);  // robot 0 chose at step 0
  EXPECT_LT(e.choice_seconds(0), 0.1f);
  for (int i = 1; i < n; ++i) EXPECT_EQ(e.choice_seconds(i), -1.0f) << "robot " << i << " had no choice";
  for (int k = n; k < e.choice_seconds_size(); ++k) EXPECT_EQ(e.choice_seconds(k), -1.0f);
  // An idle robot's message is told apart from a chosen one: robot 1 chose 3, the others none
  // (they repeat their last message, 0 at the start).
  ASSERT_EQ(e.message_choice_seconds_size(), e.length() * n);
  EXPECT_GE(e.message_choice_seconds(1), 0.0f);
  EXPECT_EQ(e.message_choice_seconds(0), -1.0f);
  EXPECT_EQ(e.messages(1), 3);
  EXPECT_EQ(e.messages(n + 1), 3) << "repeated at step 1";
  EXPECT_EQ(e.message_choice_seconds(n + 1), -1.0f);
  EXPECT_EQ(e.messages(0), 0);
}

// Without a tick the team waits anyway; an absence is still not the step's decision time.
TEST(RecordSession, AwayTimeIsNotDecisionTime) {
  auto spec = Spec("pp_easy");
  RecordOptions o = Fresh(spec, "away_wait.demo");
  o.absent_seconds = 0.2;
  o.episodes = 1;
  auto s = MakeSession(o);
  const int n = spec->num_agents();
  ASSERT_EQ(s->Post("start", nlohmann::json::object()).status, 200);
  for (int i = 0; i < n; ++i) ASSERT_EQ(Act(*s, i, envs::kStay).status, 200);
  // Step 1: robot 0 chooses, the page goes away for 0.6 s, then the others choose.
  ASSERT_EQ(Act(*s, 0, envs::kStay).status, 200);
  std::this_thread::sleep_for(std::chrono::milliseconds(600));
  for (int i = 1; i < n; ++i) ASSERT_EQ(Act(*s, i, envs::kStay).status, 200);
  ASSERT_EQ(s->State()["step"], 2);
  for (int t = 2; t < spec->max_steps; ++t) {  // stay until the cap
    for (int i = 0; i < n; ++i) ASSERT_EQ(Act(*s, i, envs::kStay).status, 200);
  }
  auto file = envs::ReadDemoFile(o.out, spec.get());
  ASSERT_TRUE(file.ok()) << file.status().message();
  const proto::DemoEpisode& e = file->episodes[0];
  EXPECT_FLOAT_EQ(e.away_seconds(0), 0.0f);
  EXPECT_GE(e.away_seconds(1), 0.55f);
  EXPECT_LT(e.step_seconds(1), 0.3f);
  EXPECT_LT(e.choice_seconds(n + 1), 0.3f) << "robot 1 chose after the absence, which is not counted";
  EXPECT_EQ(e.message_choice_seconds_size(), 0) << "no comm";
}

// An exception in the tick thread (here: the callback that publishes a finished round) ends
// the step clock with the error on the page; the process goes on (no std::terminate).
TEST(RecordSession, TickThreadFailureIsReportedNotFatal) {
  auto spec = Spec("sfc_easy");
  RecordOptions o = Fresh(spec, "tick_throw.demo");
  o.tick_seconds = 0.05;  // the smallest tick allowed
  o.episodes = 2;
  o.on_episode = [](const proto::DemoEpisode&) { throw std::runtime_error("publisher gone"); };
  o.absent_seconds = 0;  // no page polls here: never away
  auto s = MakeSession(o);
  ASSERT_NE(s, nullptr);
  ASSERT_EQ(s->Post("start", nlohmann::json::object()).status, 200);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (s->write_status().ok() && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  const Status st = s->write_status();
  ASSERT_FALSE(st.ok()) << "the round should have ended at the step cap";
  EXPECT_NE(st.message().find("publisher gone"), std::string::npos) << st.message();
  EXPECT_EQ(s->rounds_recorded(), 1);  // written before the callback failed
}

TEST(RecordSession, AppendsToItsFileAndRefusesAnotherOne) {
  auto spec = Spec("pp_easy");
  auto expert = envs::GenerateDemos(spec, 40, 11);
  ASSERT_TRUE(expert.ok());
  RecordOptions o = Fresh(spec, "append.demo", 1, 11);
  {
    auto s = MakeSession(o);
    PlayRound(*s, (*expert)[0], spec->num_agents());
  }
  {  // a second session continues with round 1's seed
    auto s = MakeSession(o);
    EXPECT_EQ(s->rounds_recorded(), 1);
    PlayRound(*s, (*expert)[1], spec->num_agents());
  }
  auto file = envs::ReadDemoFile(o.out, spec.get());
  ASSERT_TRUE(file.ok());
  ASSERT_EQ(file->episodes.size(), 2u);
  EXPECT_EQ(file->episodes[1].length(), (*expert)[1].length());
  RecordOptions other = o;
  other.seed = 12;
  EXPECT_FALSE(RecordSession::Create(other).ok());
  other = o;
  other.with_comm = true;
  EXPECT_FALSE(RecordSession::Create(other).ok());
  other = o;
  other.spec = Spec("pcp_easy");
  EXPECT_FALSE(RecordSession::Create(other).ok());
  other = o;
  other.tick_seconds = -1;
  EXPECT_FALSE(RecordSession::Create(other).ok());
  // A heuristic file is not appended to.
  const std::string heuristic = TempPath("heuristic.demo");
  ASSERT_TRUE(envs::WriteDemoFile(heuristic,
                                  envs::MakeDemoHeader(*spec, proto::DEMO_SOURCE_HEURISTIC,
                                                       "heuristic", 11),
                                  *expert).ok());
  other = o;
  other.out = heuristic;
  auto refused = RecordSession::Create(other);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find("HEURISTIC"), std::string::npos);
}

TEST(RecordSession, FiresStayHiddenUntilARobotSeesThem) {
  auto spec = Spec("fc_medium");
  RecordOptions o = Fresh(spec, "hidden.demo");
  auto s = MakeSession(o);
  const nlohmann::json state = s->State();
  std::set<std::pair<int, int>> seen;
  for (const auto& c : state["seen"]) seen.insert({c[0].get<int>(), c[1].get<int>()});
  for (const auto& f : state["fires"]) {
    EXPECT_TRUE(seen.count({f["x"].get<int>(), f["y"].get<int>()})) << "a fire no robot sees";
  }
  o.reveal = true;
  o.out = TempPath("revealed.demo");
  std::filesystem::remove(o.out);
  auto r = MakeSession(o);
  EXPECT_GE(r->State()["fires"].size(), 1u);
}

}  // namespace
}  // namespace mixture::ui
