// WatchSession without a browser: a replayed demo file puts every robot where an env stepped
// alongside says, the playback controls and their refusals, and a checkpoint's policy played
// to the end with its communication (fully connected: message vectors; attention: weights).
#include "ui/watch_session.h"

#include <chrono>
#include <cmath>
#include <filesystem>
#include <thread>

#include <gtest/gtest.h>
#include <unistd.h>

#include "common/rng.h"
#include "envs/demos/demo_gen.h"
#include "envs/demos/demo_io.h"
#include "envs/fire_commander.h"
#include "envs/predator_prey.h"
#include "actor/policy_probe.h"
#include "learner/threads.h"
#include "run/trainer.h"

namespace mixture::ui {
namespace {

constexpr uint64_t kDemoSeed = 7;

std::filesystem::path TempDir() {
  return std::filesystem::temp_directory_path() /
         ("mixture_watch_test_" + std::to_string(::getpid()));
}

std::string TempPath(const std::string& name) {
  std::filesystem::create_directories(TempDir());
  return (TempDir() / name).string();
}

// Removes the demo files and runs once every test has run.
class RemoveTempDir : public ::testing::Environment {
 public:
  void TearDown() override { std::filesystem::remove_all(TempDir()); }
};
::testing::Environment* const kRemoveTempDir =
    ::testing::AddGlobalTestEnvironment(new RemoveTempDir);

std::shared_ptr<const core::EnvSpec> Spec(const std::string& preset) {
  auto spec = core::MakeEnvSpec(preset);
  EXPECT_TRUE(spec.ok());
  return *spec;
}

// Heuristic demos of `preset` written to a file whose header carries `header_seed`.
std::string WriteDemos(const std::string& preset, int64_t min_steps,
                       std::vector<proto::DemoEpisode>* episodes, uint64_t header_seed = kDemoSeed) {
  auto spec = Spec(preset);
  auto demos = envs::GenerateDemos(spec, min_steps, kDemoSeed);
  EXPECT_TRUE(demos.ok());
  *episodes = *demos;
  const std::string path = TempPath(preset + "_" + std::to_string(header_seed) + ".demo");
  const proto::DemoHeader header =
      envs::MakeDemoHeader(*spec, proto::DEMO_SOURCE_HEURISTIC, "heuristic", header_seed);
  EXPECT_TRUE(envs::WriteDemoFile(path, header, *episodes).ok());
  return path;
}

std::unique_ptr<WatchSession> Paused(StatusOr<std::unique_ptr<WatchSession>> s) {
  EXPECT_TRUE(s.ok()) << s.status().message();
  return s.ok() ? std::move(*s) : nullptr;
}

Reply Control(WatchSession& s, const std::string& command, nlohmann::json value = nullptr) {
  nlohmann::json body = {{"command", command}};
  if (!value.is_null()) body["value"] = value;
  return s.Post("control", body);
}

// The state's robots, prey and fires against `env`'s.
void ExpectShows(const nlohmann::json& state, const envs::Env& env, const std::string& where) {
  const auto& robots = state["robots"];
  ASSERT_EQ(robots.size(), env.agent_pos().size()) << where;
  for (size_t i = 0; i < robots.size(); ++i) {
    EXPECT_EQ(robots[i]["x"], env.agent_pos()[i].x) << where << " robot " << i;
    EXPECT_EQ(robots[i]["y"], env.agent_pos()[i].y) << where << " robot " << i;
  }
  EXPECT_EQ(state["step"], env.t()) << where;
  if (const auto* pp = dynamic_cast<const envs::PredatorPrey*>(&env)) {
    ASSERT_EQ(state["prey"].size(), 1u) << where;
    EXPECT_EQ(state["prey"][0]["x"], pp->prey().x) << where;
    EXPECT_EQ(state["prey"][0]["y"], pp->prey().y) << where;
  }
  if (const auto* fire = dynamic_cast<const envs::FireEnvBase*>(&env)) {
    EXPECT_EQ(static_cast<int>(state["fires"].size()), fire->num_burning()) << where;
    for (const auto& f : state["fires"]) EXPECT_TRUE(fire->burning(f["x"], f["y"])) << where;
  }
}

class WatchDemos : public ::testing::TestWithParam<std::string> {};

TEST_P(WatchDemos, ReplayPutsEveryRobotWhereTheEnvSays) {
  std::vector<proto::DemoEpisode> episodes;
  const std::string file = WriteDemos(GetParam(), 60, &episodes);
  auto s = Paused(WatchSession::FromDemos(file, 0, {/*playing=*/false, 1.0}));
  ASSERT_NE(s, nullptr);
  auto spec = Spec(GetParam());
  auto env = envs::MakeEnv(spec);
  std::vector<float> rewards(spec->num_agents());
  const int n = spec->num_agents(), total = static_cast<int>(episodes.size());
  double steps_to_win = 0;
  nlohmann::json state = s->State();
  EXPECT_EQ(state["mode"], "watch");
  EXPECT_EQ(state["source"], "demos");
  EXPECT_EQ(state["episodes_total"], total);
  EXPECT_TRUE(state["steps_to_win_so_far"].is_null());
  for (int k = 0; k < total; ++k) {
    const proto::DemoEpisode& e = episodes[k];
    env->Reset(Rng::DeriveSeed(kDemoSeed, k));
    if (k > 0) {
      ASSERT_EQ(Control(*s, "step").status, 200);  // from the last frame to the next
    }
    state = s->State();
    ASSERT_EQ(state["episode"], k);
    ExpectShows(state, *env, "episode " + std::to_string(k) + " start");
    for (int t = 0; t < e.length(); ++t) {
      ASSERT_EQ(Control(*s, "step").status, 200);
      env->Step(e.actions().data() + t * n, rewards.data());
      state = s->State();
      ExpectShows(state, *env, "episode " + std::to_string(k) + " step " + std::to_string(t + 1));
      EXPECT_EQ(state["robots"][0]["action"], e.actions(t * n));
    }
    steps_to_win += e.won() ? e.length() : spec->max_steps;
    EXPECT_DOUBLE_EQ(state["steps_to_win_so_far"].get<double>(), steps_to_win / (k + 1));
    ASSERT_EQ(state["rounds"].size(), static_cast<size_t>(k + 1));
    EXPECT_EQ(state["last_round"]["won"], e.won());
    EXPECT_EQ(state["last_round"]["steps"], e.length());
  }
  EXPECT_EQ(state["status"], "finished");
  EXPECT_FALSE(state["playing"]);
  EXPECT_TRUE(state["error"].is_null()) << state["error"];
  EXPECT_TRUE(state["attention"].is_null());
  EXPECT_TRUE(state["message_vectors"].is_null());
  EXPECT_TRUE(s->error().ok());
  EXPECT_EQ(Control(*s, "step").status, 409);
  EXPECT_EQ(Control(*s, "play").status, 409);
}

INSTANTIATE_TEST_SUITE_P(Presets, WatchDemos, ::testing::Values("pp_easy", "fc_easy"));

TEST(WatchSession, ReplayFromTheWrongSeedReportsAMismatch) {
  std::vector<proto::DemoEpisode> episodes;
  const std::string file = WriteDemos("pp_easy", 20, &episodes, kDemoSeed + 1);
  auto s = Paused(WatchSession::FromDemos(file, 1, {false, 1.0}));
  ASSERT_NE(s, nullptr);
  for (int t = 0; t < episodes[0].length() + 1 && !s->finished(); ++t) {
    ASSERT_EQ(Control(*s, "step").status, 200);
  }
  const nlohmann::json state = s->State();
  ASSERT_TRUE(state["error"].is_string());
  EXPECT_NE(state["error"].get<std::string>().find("episode 0"), std::string::npos) << state["error"];
  EXPECT_FALSE(s->error().ok());
}

TEST(WatchSession, ControlsAndTheirRefusals) {
  std::vector<proto::DemoEpisode> episodes;
  const std::string file = WriteDemos("pp_easy", 40, &episodes);
  auto s = Paused(WatchSession::FromDemos(file, 2, {false, 1.0}));
  ASSERT_NE(s, nullptr);
  nlohmann::json state = s->State();
  EXPECT_EQ(state["episodes_total"], 2);
  EXPECT_FALSE(state["playing"]);
  const int64_t v0 = state["version"];
  for (const nlohmann::json& body :
       {nlohmann::json::object(), nlohmann::json{{"command", 3}}, nlohmann::json{{"command", "jump"}},
        nlohmann::json{{"command", "speed"}}, nlohmann::json{{"command", "speed"}, {"value", "2"}},
        nlohmann::json{{"command", "speed"}, {"value", 0.05}},
        nlohmann::json{{"command", "speed"}, {"value", 50.5}},
        nlohmann::json{{"command", "speed"}, {"value", -1}}}) {
    const Reply r = s->Post("control", body);
    EXPECT_EQ(r.status, 400) << body;
    EXPECT_TRUE(r.body["error"].is_string()) << body;
  }
  EXPECT_EQ(s->Post("action", {{"robot", 0}, {"action", 1}}).status, 404);
  EXPECT_EQ(s->State()["version"], v0);  // refusals change nothing

  ASSERT_EQ(Control(*s, "speed", 2.0).status, 200);
  state = s->State();
  EXPECT_EQ(state["speed"], 2.0);
  EXPECT_DOUBLE_EQ(state["tick_seconds"].get<double>(), 0.25);
  EXPECT_GT(state["version"].get<int64_t>(), v0);
  ASSERT_EQ(Control(*s, "step").status, 200);
  EXPECT_EQ(s->State()["step"], 1);
  EXPECT_FALSE(s->State()["playing"]);

  // Playing at speed 50 (a step every 10 ms) advances by itself; pause stops it.
  ASSERT_EQ(Control(*s, "speed", 50).status, 200);
  const int64_t before_play = s->State()["version"];
  ASSERT_EQ(Control(*s, "play").status, 200);
  EXPECT_TRUE(s->State()["playing"]);
  const auto patience = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (s->State()["version"].get<int64_t>() < before_play + 4 &&  // play and 3 steps
         std::chrono::steady_clock::now() < patience) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ASSERT_EQ(Control(*s, "pause").status, 200);
  state = s->State();
  EXPECT_FALSE(state["playing"]);
  const int64_t paused_version = state["version"];
  EXPECT_GE(paused_version, before_play + 5);  // play, 3 steps, pause
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  EXPECT_EQ(s->State()["version"], paused_version);

  ASSERT_EQ(Control(*s, "play").status, 200);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (!s->finished() && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_TRUE(s->finished());
  state = s->State();
  EXPECT_EQ(state["status"], "finished");
  EXPECT_FALSE(state["playing"]);
  EXPECT_EQ(state["rounds"].size(), 2u);
  EXPECT_TRUE(state["error"].is_null()) << state["error"];
}

TEST(WatchSession, BadSourcesAreRefused) {
  EXPECT_FALSE(WatchSession::FromDemos(TempPath("missing.demo")).ok());
  EXPECT_FALSE(WatchSession::FromCheckpoint(TempPath("no_run/best"), 1, 0).ok());
  std::vector<proto::DemoEpisode> episodes;
  const std::string file = WriteDemos("pp_easy", 5, &episodes);
  EXPECT_FALSE(WatchSession::FromDemos(file, 0, {false, 0.01}).ok());
  EXPECT_FALSE(WatchSession::FromDemos(file, -1).ok());
}

// A tiny run of `method` on pp_easy (2 iterations); returns its best/ checkpoint.
std::string TrainTiny(core::Method method, const std::string& name) {
  model::SetComputeThreads(1);
  const std::string dir = TempPath(name);
  std::filesystem::remove_all(dir);
  run::TrainOptions options;
  options.config = *core::ReferenceTrainerConfig("pp_easy", method);
  options.config.iterations = 2;
  options.config.rollout_steps = 256;
  options.config.num_envs = 4;
  options.config.eval_every = 1;
  options.config.eval_episodes = 4;
  options.config.final_repeats = 1;
  options.config.demo_steps = 200;
  options.out_dir = dir;
  options.progress = false;
  auto summary = run::Train(options);
  EXPECT_TRUE(summary.ok()) << summary.status().ToString();
  return dir + "/best";
}

// Steps a paused session to its end; returns the states after each step.
std::vector<nlohmann::json> PlayToTheEnd(WatchSession& s, int limit) {
  std::vector<nlohmann::json> states;
  for (int k = 0; k < limit && !s.finished(); ++k) {
    EXPECT_EQ(Control(s, "step").status, 200);
    states.push_back(s.State());
  }
  EXPECT_TRUE(s.finished());
  return states;
}

TEST(WatchCheckpoint, FullyConnectedPolicyPlaysToTheEndWithMessageVectors) {
  const std::string best = TrainTiny(core::Method::kMixture, "mixture_run");  // FC comm at easy
  auto s = Paused(WatchSession::FromCheckpoint(best, 3, 5, {false, 1.0}));
  ASSERT_NE(s, nullptr);
  auto spec = Spec("pp_easy");
  const int n = spec->num_agents();
  const auto states = PlayToTheEnd(*s, 3 * (spec->max_steps + 1));
  ASSERT_FALSE(states.empty());
  const nlohmann::json& last = states.back();
  EXPECT_EQ(last["source"], "checkpoint");
  EXPECT_EQ(last["method"], "mixture");
  EXPECT_EQ(last["status"], "finished");
  EXPECT_EQ(last["rounds"].size(), 3u);
  EXPECT_TRUE(last["steps_to_win_so_far"].is_number());
  EXPECT_TRUE(last["error"].is_null()) << last["error"];
  EXPECT_TRUE(last["attention"].is_null());
  ASSERT_TRUE(last["message_vectors"].is_array());
  ASSERT_EQ(static_cast<int>(last["message_vectors"].size()), n);
  EXPECT_EQ(last["message_vectors"][0].size(), 64u);  // H at easy
  for (const auto& r : last["robots"]) {
    EXPECT_GE(r["action"].get<int>(), 0);
    EXPECT_LT(r["action"].get<int>(), r["num_actions"].get<int>());
  }
}

TEST(WatchCheckpoint, AttentionPolicyRowsSumToOne) {
  const std::string best = TrainTiny(core::Method::kBcDc, "bc_dc_run");  // attention comm
  auto s = Paused(WatchSession::FromCheckpoint(best, 2, 1, {false, 1.0}));
  ASSERT_NE(s, nullptr);
  auto spec = Spec("pp_easy");
  const size_t n = spec->num_agents();
  int checked = 0;
  for (const nlohmann::json& state : PlayToTheEnd(*s, 2 * (spec->max_steps + 1))) {
    if (state["attention"].is_null()) continue;  // an episode's first frame
    ASSERT_EQ(state["attention"].size(), n);
    for (const auto& row : state["attention"]) {
      ASSERT_EQ(row.size(), n);
      double sum = 0;
      for (const auto& w : row) {
        EXPECT_GE(w.get<double>(), 0.0);
        sum += w.get<double>();
      }
      EXPECT_NEAR(sum, 1.0, 1e-5);
    }
    EXPECT_EQ(state["message_vectors"].size(), n);
    ++checked;
  }
  EXPECT_GT(checked, 0);
  EXPECT_TRUE(s->error().ok()) << s->error().message();
}

TEST(WatchRun, TakesTheFeedsNewestWeightsAtEveryEpisodeStart) {
  const std::string best = TrainTiny(core::Method::kMixture, "followed_run");
  auto checkpoint = actor::LoadPolicyCheckpoint(best);
  ASSERT_TRUE(checkpoint.ok()) << checkpoint.status().message();
  auto config = run::LoadRunConfig(best + "/../config.pbtxt");
  ASSERT_TRUE(config.ok()) << config.status().message();
  PolicyUpdate first{checkpoint->weights, 1, 1};
  std::vector<PolicyUpdate> queue = {{checkpoint->weights, 7, 3}, {checkpoint->weights, 8, 4}};
  queue[1].weights.layout_hash ^= 1;  // a sample that does not fit the model
  size_t next = 0;
  PolicyFeed feed = [&](PolicyUpdate* u) {
    if (next >= queue.size()) return false;
    *u = queue[next++];
    return true;
  };
  auto s = Paused(WatchSession::FromRun(*config, "test-run", first, feed, 3, 4, {false, 1.0}));
  ASSERT_NE(s, nullptr);
  nlohmann::json state = s->State();
  EXPECT_EQ(state["source"], "run");
  EXPECT_EQ(state["run_id"], "test-run");
  EXPECT_EQ(state["policy_version"], 7);  // episode 0 started with the feed's newest
  EXPECT_EQ(state["iteration"], 3);
  EXPECT_TRUE(state["error"].is_null());
  while (s->State()["episode"] == 0) ASSERT_EQ(Control(*s, "step").status, 200);
  state = s->State();
  EXPECT_EQ(state["policy_version"], 7);  // the misfit sample was refused ...
  ASSERT_TRUE(state["error"].is_string());  // ... and said so
  EXPECT_NE(state["error"].get<std::string>().find("policy version 8"), std::string::npos);
  PlayToTheEnd(*s, 3 * (state["max_steps"].get<int>() + 1));
  EXPECT_EQ(next, queue.size());
  auto bad = first;
  bad.weights.values.pop_back();
  EXPECT_FALSE(WatchSession::FromRun(*config, "test-run", bad, nullptr, 0, 0).ok());
  EXPECT_FALSE(WatchSession::FromRun(*config, "test-run", first, nullptr, -1, 0).ok());
}

TEST(WatchCheckpoint, DiscreteCommPolicyShowsItsMessages) {
  const std::string best = TrainTiny(core::Method::kMarl, "marl_run");  // 26 symbols
  auto s = Paused(WatchSession::FromCheckpoint(best, 1, 2, {false, 1.0}));
  ASSERT_NE(s, nullptr);
  auto spec = Spec("pp_easy");
  const auto states = PlayToTheEnd(*s, spec->max_steps + 1);
  ASSERT_FALSE(states.empty());
  const nlohmann::json& first = states.front();
  EXPECT_TRUE(first["with_comm"]);
  EXPECT_TRUE(first["attention"].is_null());
  ASSERT_EQ(first["message_vectors"].size(), static_cast<size_t>(spec->num_agents()));
  for (const auto& row : first["message_vectors"]) {
    ASSERT_EQ(row.size(), static_cast<size_t>(core::kCommSize));
    double sum = 0;
    for (const auto& p : row) sum += p.get<double>();
    EXPECT_NEAR(sum, 1.0, 1e-5);
  }
  for (const auto& r : first["robots"]) {
    EXPECT_GE(r["message"].get<int>(), 0);
    EXPECT_LT(r["message"].get<int>(), core::kCommSize);
  }
  EXPECT_TRUE(s->error().ok()) << s->error().message();
}

}  // namespace
}  // namespace mixture::ui
