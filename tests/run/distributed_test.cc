// The distributed runtime end to end, with real processes on loopback DDS: a pp_easy run with
// replay + learner + 2 actors learns; actors and the learner survive kill -9; a foreign
// writer's malformed or oversized samples are dropped and counted; two runs on one domain
// never see each other's samples.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <tuple>

#include "checkpoint.pb.h"
#include "common/file_util.h"
#include "common/text_proto.h"
#include "envs/demos/demo_io.h"
#include "envs/heuristics/policy_stats.h"
#include "core/policy_layout.h"
#include "run/trainer.h"
#include "tests/common/dds/dds_test_util.h"

namespace mixture {
namespace {

using testing::MetricsWatch;
using testing::Process;

std::string Slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

double JsonNumber(const std::string& json, const std::string& key) {
  std::smatch m;
  if (!std::regex_search(json, m, std::regex("\"" + key + "\": ([-0-9.e+]+)"))) return NAN;
  return std::stod(m[1]);
}

// A run directory with config.pbtxt and demos for pp_easy MixTURE.
struct RunDir {
  std::string dir, config, demos;
  core::TrainerConfig c;
  static RunDir Make(const std::string& name, int iterations) {
    RunDir r;
    r.dir = testing::TempDir(name);
    r.c = *core::ReferenceTrainerConfig("pp_easy", core::Method::kMixture);
    r.c.iterations = iterations;
    r.c.eval_episodes = 20;
    r.c.final_repeats = 2;
    r.c.demo_steps = 3000;
    auto spec = *core::MakeEnvSpec("pp_easy");
    EXPECT_TRUE(run::WriteRunConfig(r.c, r.dir).ok());
    auto demos = run::PrepareDemoFile(r.c, spec, r.dir);
    EXPECT_TRUE(demos.ok());
    r.config = r.dir + "/config.pbtxt";
    r.demos = *demos;
    return r;
  }
};

std::vector<std::string> RunArgs(const std::string& role, const std::string& run,
                                 std::vector<std::string> more) {
  std::vector<std::string> a = {role, "--run-id", run};
  a.insert(a.end(), more.begin(), more.end());
  return a;
}

TEST(Distributed, PpEasyRunWithTwoActorsBeatsRandom) {
  testing::UseLoopbackProfile();
  const std::string dir = testing::TempDir("dist_learn");
  {
    std::ofstream cfg(dir + ".pbtxt");
    cfg << "final_repeats: 3\n";
  }
  Process train(MIXTURE_BIN,
                {"train", "--preset", "pp_easy", "--method", "mixture", "--iterations", "60", "--max-policy-lag", "0",
                 "--actors", "2", "--config", dir + ".pbtxt", "--out", dir + "/run", "--quiet",
                 "--run-id", testing::UniqueRunId("learn")},
                dir + "/train.log");
  const int rc = train.Wait(600);
  ASSERT_EQ(rc, 0) << train.log_text();
  const std::string json = Slurp(dir + "/run/summary.json");
  const double trained = JsonNumber(json, "steps_to_win_mean");
  const double win = JsonNumber(json, "win_rate");
  EXPECT_EQ(JsonNumber(json, "iterations"), 60);
  auto spec = *core::MakeEnvSpec("pp_easy");
  const auto random = envs::RunReferencePolicy(spec, envs::ReferencePolicy::kRandom, 1000, 1);
  const double random_mean = envs::Summarize(random.lengths).mean;
  EXPECT_LT(trained, random_mean - 2.0) << "distributed " << trained << " vs random " << random_mean;
  EXPECT_GT(win, random.won_fraction + 0.2);
  for (const char* f : {"logs/replay.log", "logs/learner.log", "logs/actor-0.log", "logs/actor-1.log",
                        "logs/eval.log", "evals.csv", "best/weights.bin", "state/manifest.pbtxt"}) {
    EXPECT_TRUE(std::filesystem::exists(dir + "/run/" + f)) << f;
  }
  // The learning curve of the run as a PNG (gnuplot).
  Process plot(MIXTURE_BIN, {"plot", "--csv", dir + "/run/evals.csv", "--out", dir + "/curve.png"},
               dir + "/plot.log");
  ASSERT_EQ(plot.Wait(60), 0) << plot.log_text();
  const std::string png = Slurp(dir + "/curve.png");
  ASSERT_GT(png.size(), 1000u);
  EXPECT_EQ(png.substr(1, 3), "PNG");
}

TEST(Distributed, SurvivesKilledActorsAndAKilledLearner) {
  testing::UseLoopbackProfile();
  RunDir r = RunDir::Make("dist_fault", 1000);
  const std::string run = testing::UniqueRunId("fault");
  auto participant = *dds::Participant::Create(-1, dds::RunPartition(run));
  MetricsWatch metrics(*participant);
  auto control = *dds::Writer<mixture_msg_Control>::Create(*participant);
  const std::string bin = MIXTURE_BIN, logs = r.dir;
  Process replay(bin, RunArgs("replay", run, {"--config", r.config, "--demos", r.demos}), logs + "/replay.log");
  auto learner_args = RunArgs("learner", run, {"--dir", r.dir, "--checkpoint-every", "1"});
  auto learner = std::make_unique<Process>(bin, learner_args, logs + "/learner.log");
  auto actor_args = [&](int id) {
    return RunArgs("actor", run, {"--config", r.config, "--id", std::to_string(id), "--envs", "8"});
  };
  Process actor0(bin, actor_args(0), logs + "/actor-0.log");
  auto actor1 = std::make_unique<Process>(bin, actor_args(1), logs + "/actor-1.log");
  auto iteration = [&] { return metrics.Get("learner/0", "iteration"); };
  ASSERT_TRUE(metrics.WaitFor(120, [&] { return iteration() >= 2; })) << learner->log_text();

  // `top` sees every process of the run, and records them.
  {
    Process top(MIXTURE_BIN, {"top", "--run-id", run, "--once", "--json", "--wait", "3", "--csv",
                              r.dir + "/top.csv"}, r.dir + "/top.json");
    ASSERT_EQ(top.Wait(30), 0) << top.log_text();
    const std::string snapshot = top.log_text();
    for (const char* source : {"\"replay/0\"", "\"learner/0\"", "\"actor/0\"", "\"actor/1\""}) {
      EXPECT_NE(snapshot.find(source), std::string::npos) << source << " missing in " << snapshot;
    }
    EXPECT_NE(Slurp(r.dir + "/top.csv").find(",learner/0,learner,"), std::string::npos);
  }

  // kill -9 one actor: the replay reports the lost source and training goes on.
  actor1->Kill(SIGKILL);
  const double at_kill = iteration();
  auto replay_metric = [&](const char* name) { return metrics.Get("replay/0", name); };
  EXPECT_TRUE(metrics.WaitFor(30, [&] { return replay_metric("lost_events") >= 1; }))
      << replay.log_text();
  EXPECT_EQ(replay_metric("lost_actors"), 1) << replay.log_text();
  EXPECT_EQ(replay_metric("live_actors"), 1) << "actor 0 stays, actor 1 is lost";
  EXPECT_TRUE(metrics.WaitFor(90, [&] { return iteration() >= at_kill + 2; }))
      << "training stopped after the actor died";

  // A restarted actor gets the weights within 2 s (its own first_weights_seconds), and the
  // replay counts it live again.
  metrics.Forget("actor/1");
  actor1 = std::make_unique<Process>(bin, actor_args(1), logs + "/actor-1b.log");
  auto first_weights = [&] { return metrics.Get("actor/1", "first_weights_seconds"); };
  ASSERT_TRUE(metrics.WaitFor(60, [&] { return first_weights() >= 0; })) << actor1->log_text();
  EXPECT_LT(first_weights(), 2.0) << actor1->log_text();
  EXPECT_GE(metrics.Get("actor/1", "policy_version"), 0);
  EXPECT_TRUE(metrics.WaitFor(20, [&] {
    return replay_metric("lost_actors") == 0 && replay_metric("live_actors") == 2;
  })) << replay.log_text();

  // kill -9 the learner: the checkpoint is intact and --resume continues the versions.
  const double seen_version = metrics.Get("learner/0", "policy_version");
  learner->Kill(SIGKILL);
  RecoverDirectory(r.dir + "/state");
  proto::CheckpointManifest manifest;
  ASSERT_TRUE(LoadTextProto(r.dir + "/state/manifest.pbtxt", &manifest).ok());
  EXPECT_GE(manifest.policy_version(), seen_version) << "the checkpoint is written before publishing";
  learner_args.push_back("--resume");
  metrics.Forget("learner/0");  // from here on, only the restarted learner's values
  learner = std::make_unique<Process>(bin, learner_args, logs + "/learner-2.log");
  std::vector<double> versions;
  ASSERT_TRUE(metrics.WaitFor(120, [&] {
    const double v = metrics.Get("learner/0", "policy_version");
    if (v >= 0 && (versions.empty() || versions.back() != v)) versions.push_back(v);
    return v >= manifest.policy_version() + 3;
  })) << learner->log_text();
  // Versions after the restart start at the checkpoint and only increase.
  EXPECT_GE(versions.front(), manifest.policy_version());
  for (size_t i = 1; i < versions.size(); ++i) EXPECT_GT(versions[i], versions[i - 1]);
  EXPECT_GT(metrics.Get("learner/0", "iteration"), manifest.iteration());
  EXPECT_NE(learner->log_text().find("resumed at iteration"), std::string::npos);

  mixture_msg_Control stop{};
  stop.generation = dds::NowNs();
  stop.command = mixture_msg_COMMAND_STOP;
  ASSERT_TRUE(control.Write(stop).ok());
  EXPECT_TRUE(control.WaitForAcks(DDS_SECS(10)).ok()) << "a role never acknowledged STOP";
  EXPECT_EQ(learner->Wait(60), 0) << learner->log_text();
  EXPECT_EQ(replay.Wait(30), 0);
  EXPECT_EQ(actor0.Wait(30), 0);
  EXPECT_EQ(actor1->Wait(30), 0);
  proto::CheckpointManifest final_manifest;
  ASSERT_TRUE(LoadTextProto(r.dir + "/state/manifest.pbtxt", &final_manifest).ok());
  EXPECT_GE(final_manifest.iteration(), manifest.iteration() + 3);
}

TEST(Distributed, ForeignMalformedSamplesAreDroppedAndOtherRunsInvisible) {
  testing::UseLoopbackProfile();
  RunDir r = RunDir::Make("dist_bad", 10);
  const std::string run = testing::UniqueRunId("bad");
  Process replay(MIXTURE_BIN, RunArgs("replay", run, {"--config", r.config}), r.dir + "/replay.log");
  auto mine = *dds::Participant::Create(-1, dds::RunPartition(run));
  auto other = *dds::Participant::Create(-1, dds::RunPartition(run + "-other"));
  MetricsWatch metrics(*mine);
  auto writer = *dds::Writer<mixture_msg_Trajectory>::Create(*mine);
  auto foreign_run = *dds::Writer<mixture_msg_Trajectory>::Create(*other);
  ASSERT_TRUE(writer.WaitForReaders(1, DDS_SECS(30)).ok());

  auto spec = *core::MakeEnvSpec("pp_easy");
  const auto layout = core::PolicyLayout(*spec, r.c.model);
  const dds::ChunkShape shape = dds::MakeChunkShape(*spec, 0, r.c.model.hidden, layout.layout_hash);
  core::TrajectoryChunk c = testing::ValidChunk(shape, 0);
  mixture_msg_Trajectory good;
  dds::ToMessage(c, 9, 0, shape, &good);
  // As the actor does: a write that times out (the 64 MiB sample is still being acknowledged
  // on a loaded machine) is retried, up to 30 times; any other error fails.
  auto write = [&](const mixture_msg_Trajectory& m) {
    int attempts = 0;
    return writer.WriteRetrying(m, [&] { return ++attempts >= 30; });
  };

  // A valid chunk of another run on the same domain: never seen by this replay.
  ASSERT_TRUE(foreign_run.Write(good).ok());
  // Malformed (short observations) and oversized (64 MiB of observations for 4 steps).
  core::TrajectoryChunk bad = c;
  bad.obs.pop_back();
  mixture_msg_Trajectory bad_msg;
  dds::ToMessage(bad, 9, 1, shape, &bad_msg);
  ASSERT_TRUE(write(bad_msg).ok());
  core::TrajectoryChunk huge = c;
  huge.obs.assign(16 << 20, 1.f);
  mixture_msg_Trajectory huge_msg;
  dds::ToMessage(huge, 9, 2, shape, &huge_msg);
  ASSERT_TRUE(write(huge_msg).ok());
  // And one good chunk of this run; the replay has them all once it acknowledged them.
  ASSERT_TRUE(write(good).ok());
  ASSERT_TRUE(writer.WaitForAcks(DDS_SECS(60)).ok()) << replay.log_text();

  EXPECT_TRUE(metrics.WaitFor(30, [&] {
    return metrics.Get("replay/0", "dropped_invalid") >= 2 && metrics.Get("replay/0", "inserted_steps") >= 4;
  })) << replay.log_text();
  EXPECT_EQ(metrics.Get("replay/0", "dropped_invalid"), 2);
  EXPECT_EQ(metrics.Get("replay/0", "inserted_steps"), 4) << "the other run's chunk must stay invisible";
  EXPECT_TRUE(replay.running());
  const std::string log = replay.log_text();
  EXPECT_NE(log.find("dropped a Trajectory sample from actor 9"), std::string::npos) << log;
  // Live demonstrations from another process join the expert table.
  Process publish(MIXTURE_BIN, {"publish-demos", "--run-id", run, "--file", r.demos}, r.dir + "/publish.log");
  ASSERT_EQ(publish.Wait(60), 0) << publish.log_text();
  auto header = envs::ReadDemoFile(r.demos, spec.get());
  ASSERT_TRUE(header.ok());
  const double episodes = static_cast<double>(header->episodes.size());
  EXPECT_TRUE(metrics.WaitFor(20, [&] { return metrics.Get("replay/0", "expert_episodes") >= episodes; }))
      << metrics.Get("replay/0", "expert_episodes") << " of " << episodes;
  replay.Kill(SIGTERM);
}

}  // namespace
}  // namespace mixture

namespace mixture {
namespace {

// Issue 13 §2: demonstrations published while a distributed run trains reach the learner's
// expert set without a restart, are written to RUN/expert.demo, and a whole-run --resume after
// a kill -9 of the learner keeps every one (the replay starts with expert.demo; the same
// episodes published again are recognised by their origin and dropped).
TEST(Distributed, LiveDemonstrationsJoinARunningTrainingAndSurviveAResume) {
  testing::UseLoopbackProfile();
  const std::string dir = testing::TempDir("dist_live");
  const std::string bin = MIXTURE_BIN;
  for (const auto& [name, steps, seed] : {std::tuple<const char*, const char*, const char*>{"a", "200", "1"},
                                          {"b", "150", "2"}}) {
    Process gen(bin, {"demos", "generate", "--env", "pp_easy", "--steps", steps, "--seed", seed, "--out",
                      dir + "/" + name + ".demo"}, dir + "/generate.log");
    ASSERT_EQ(gen.Wait(60), 0) << gen.log_text();
  }
  auto spec = *core::MakeEnvSpec("pp_easy");
  const envs::Demonstrations a = *envs::ReadDemoFile(dir + "/a.demo", spec.get());
  const envs::Demonstrations b = *envs::ReadDemoFile(dir + "/b.demo", spec.get());
  const double na = static_cast<double>(a.episodes.size()), nb = static_cast<double>(b.episodes.size());
  const double steps = static_cast<double>(a.header.num_steps() + b.header.num_steps());
  {
    std::ofstream cfg(dir + "/cfg.pbtxt");
    cfg << "demo_file: \"" << dir << "/a.demo\"\n";
  }
  const std::string out = dir + "/run";
  auto train_args = [&](const std::string& run, bool resume) {
    // --max-restarts 0: the learner killed below stops the run (as before restarts existed).
    std::vector<std::string> args = {"train", "--run-id", run, "--actors", "1", "--quiet", "--max-restarts", "0"};
    if (resume) {
      args.insert(args.end(), {"--resume", out});
    } else {
      args.insert(args.end(), {"--preset", "pp_easy", "--method", "mixture", "--iterations", "1000",
                               "--config", dir + "/cfg.pbtxt", "--out", out});
    }
    return args;
  };
  auto publish = [&](const std::string& run, const std::string& log) {
    Process p(bin, {"publish-demos", "--run-id", run, "--file", dir + "/b.demo", "--source-id", "7"}, log);
    return p.Wait(60) == 0 ? std::string() : p.log_text();
  };

  // A run on a.demo; b.demo's episodes are published while it trains.
  const std::string run1 = testing::UniqueRunId("live");
  auto p1 = *dds::Participant::Create(-1, dds::RunPartition(run1));
  MetricsWatch m1(*p1);
  auto train = std::make_unique<Process>(bin, train_args(run1, false), dir + "/train-1.log");
  ASSERT_TRUE(m1.WaitFor(60, [&] { return m1.Get("learner/0", "iteration") >= 1; }))
      << train->log_text() << Slurp(out + "/logs/learner.log");
  EXPECT_EQ(m1.Get("learner/0", "expert_episodes"), na);
  EXPECT_EQ(m1.Get("learner/0", "live_episodes"), 0);
  EXPECT_FALSE(std::filesystem::exists(out + "/expert.demo")) << "written once the set holds live episodes";
  ASSERT_EQ(publish(run1, dir + "/publish-1.log"), "");
  // A sample of another env is rejected by the replay (counted, never added).
  {
    auto writer = *dds::Writer<mixture_msg_Demonstration>::Create(*p1);
    proto::DemoHeader other = a.header;
    other.set_preset("fc_easy");
    mixture_msg_Demonstration m;
    dds::ToMessage(a.episodes[0], 8, 0, other, &m);
    ASSERT_TRUE(writer.WaitForReaders(1, DDS_SECS(30)).ok());
    ASSERT_TRUE(writer.Write(m).ok());
    ASSERT_TRUE(writer.WaitForAcks(DDS_SECS(10)).ok()) << "the replay never acknowledged it";
    EXPECT_TRUE(m1.WaitFor(20, [&] { return m1.Get("replay/0", "live_rejected") >= 1; }));
  }
  // The same learner process takes them in: its live count is since its start.
  const double iteration = m1.Get("learner/0", "iteration");
  ASSERT_TRUE(m1.WaitFor(30, [&] { return m1.Get("learner/0", "expert_episodes") == na + nb; }))
      << m1.Get("learner/0", "expert_episodes") << " of " << na + nb << "\n" << Slurp(out + "/logs/learner.log");
  EXPECT_EQ(m1.Get("learner/0", "live_episodes"), nb);
  EXPECT_EQ(m1.Get("learner/0", "live_rejected"), 0);
  EXPECT_EQ(m1.Get("learner/0", "expert_steps"), steps);
  EXPECT_EQ(m1.Get("replay/0", "live_episodes"), nb);
  EXPECT_EQ(m1.Get("replay/0", "expert_episodes"), na + nb);
  EXPECT_TRUE(train->running());
  auto saved = envs::ReadDemoFile(out + "/expert.demo", spec.get());
  ASSERT_TRUE(saved.ok()) << saved.status().ToString();
  ASSERT_EQ(saved->episodes.size(), a.episodes.size() + b.episodes.size());
  EXPECT_EQ(saved->episodes[0].origin(), "");
  EXPECT_EQ(saved->episodes[a.episodes.size()].origin(), "7:0");
  EXPECT_EQ(saved->episodes.back().origin(), "7:" + std::to_string(b.episodes.size() - 1));
  // `top` shows the learner's expert episodes and its live / rejected counts.
  {
    Process top(bin, {"top", "--run-id", run1, "--once", "--wait", "2"}, dir + "/top.txt");
    ASSERT_EQ(top.Wait(30), 0) << top.log_text();
    std::smatch row;
    const std::string table = top.log_text();
    ASSERT_TRUE(std::regex_search(table, row, std::regex("\\n(learner/0 [^\\n]*)"))) << table;
    const std::string expect = " " + std::to_string(a.episodes.size() + b.episodes.size()) + " +" +
                               std::to_string(b.episodes.size()) + "/0$";
    EXPECT_TRUE(std::regex_search(row[1].str(), std::regex(expect))) << table;
    EXPECT_NE(table.find("live/rej"), std::string::npos) << table;
  }
  // The learner trains on with them.
  ASSERT_TRUE(m1.WaitFor(30, [&] { return m1.Get("learner/0", "iteration") >= iteration + 2; }));

  // kill -9 the learner: train stops the run; --resume restarts it on expert.demo.
  ASSERT_EQ(std::system(("pkill -9 -f 'mixture learne[r] --run-id " + run1 + "'").c_str()), 0);
  EXPECT_NE(train->Wait(90), 0);
  proto::CheckpointManifest manifest;
  ASSERT_TRUE(LoadTextProto(out + "/state/manifest.pbtxt", &manifest).ok());
  const std::string run2 = testing::UniqueRunId("live2");
  auto p2 = *dds::Participant::Create(-1, dds::RunPartition(run2));
  MetricsWatch m2(*p2);
  train = std::make_unique<Process>(bin, train_args(run2, true), dir + "/train-2.log");
  ASSERT_TRUE(m2.WaitFor(60, [&] { return m2.Get("learner/0", "iteration") >= manifest.iteration() + 1; }))
      << train->log_text() << Slurp(out + "/logs/learner.log");
  EXPECT_EQ(m2.Get("learner/0", "expert_episodes"), na + nb);
  EXPECT_EQ(m2.Get("learner/0", "expert_steps"), steps);
  EXPECT_EQ(m2.Get("learner/0", "live_episodes"), 0) << "fetched at start, not live";
  // The replay's Metrics come once a second: the learner can be an iteration ahead of them.
  EXPECT_TRUE(m2.WaitFor(10, [&] { return m2.Get("replay/0", "expert_episodes") == na + nb; }))
      << m2.Get("replay/0", "expert_episodes");
  EXPECT_NE(Slurp(out + "/logs/replay.log").find("from " + out + "/expert.demo"), std::string::npos);
  // The same episodes published again (a live source that outlived a replay): dropped.
  ASSERT_EQ(publish(run2, dir + "/publish-2.log"), "");
  EXPECT_TRUE(m2.WaitFor(20, [&] { return m2.Get("replay/0", "live_duplicates") == nb; }));
  EXPECT_EQ(m2.Get("replay/0", "expert_episodes"), na + nb);
  EXPECT_EQ(m2.Get("learner/0", "expert_episodes"), na + nb);
  kill(train->pid(), SIGINT);
  EXPECT_NE(train->Wait(90), -1) << "train did not stop";
}

bool AnyProcessOf(const std::string& run) {
  // (the bracket keeps the pattern from matching the shell that runs pgrep)
  return std::system(("pgrep -f 'run-i[d] " + run + "' > /dev/null").c_str()) == 0;
}

TEST(Distributed, TrainStopsCleanlyOnCtrlCAndFailsWhenAChildDies) {
  testing::UseLoopbackProfile();
  const std::string dir = testing::TempDir("dist_train");
  // The learner's iteration metric of the run (train's children publish on its partition).
  auto wait_for_iteration = [&](const std::string& run) {
    auto participant = *dds::Participant::Create(-1, dds::RunPartition(run));
    MetricsWatch metrics(*participant);
    return metrics.WaitFor(60, [&] { return metrics.Get("learner/0", "iteration") >= 2; });
  };
  // Ctrl-C: the children stop, the learner's state is saved, the exit code says so.
  const std::string run1 = testing::UniqueRunId("sigint");
  Process a(MIXTURE_BIN, {"train", "--preset", "pp_easy", "--method", "mixture", "--iterations", "1000",
                          "--actors", "1", "--out", dir + "/a", "--run-id", run1, "--quiet"},
            dir + "/a.log");
  ASSERT_TRUE(wait_for_iteration(run1)) << a.log_text() << Slurp(dir + "/a/logs/learner.log");
  kill(a.pid(), SIGINT);
  const int rc = a.Wait(90);
  EXPECT_NE(rc, 0);
  EXPECT_NE(a.log_text().find("--resume"), std::string::npos) << a.log_text();
  EXPECT_FALSE(AnyProcessOf(run1)) << "children left running";
  proto::CheckpointManifest m;
  EXPECT_TRUE(LoadTextProto(dir + "/a/state/manifest.pbtxt", &m).ok());
  EXPECT_GE(m.iteration(), 2);

  // A child killed with restarts off (tests/run/faults_test.cc has them on): train stops the
  // others and exits non-zero naming it.
  const std::string run2 = testing::UniqueRunId("childdies");
  Process b(MIXTURE_BIN, {"train", "--preset", "pp_easy", "--method", "mixture", "--iterations", "1000",
                          "--actors", "1", "--out", dir + "/b", "--run-id", run2, "--quiet", "--max-restarts", "0"},
            dir + "/b.log");
  ASSERT_TRUE(wait_for_iteration(run2)) << b.log_text() << Slurp(dir + "/b/logs/learner.log");
  ASSERT_EQ(std::system(("pkill -9 -f 'mixture learne[r] --run-id " + run2 + "'").c_str()), 0);
  const int rc2 = b.Wait(90);
  EXPECT_NE(rc2, 0);
  EXPECT_NE(rc2, -1) << "train did not exit";
  EXPECT_NE(b.log_text().find("learner was killed by signal 9"), std::string::npos) << b.log_text();
  EXPECT_FALSE(AnyProcessOf(run2)) << "children left running";
}

}  // namespace
}  // namespace mixture
