// The contract for outside tools (docs/protocol.md, issue 15 §5), against real role processes
// on loopback DDS: the Metrics table of docs/protocol.md lists exactly the names each role
// publishes (both ways) and their values before the first data; the learner keeps its last
// losses after its last iteration; `mixture top --json` writes no key twice.
#include <gtest/gtest.h>

#include <fstream>
#include <set>
#include <sstream>
#include <vector>

#include <nlohmann/json.hpp>

#include "run/trainer.h"
#include "tests/common/dds/dds_test_util.h"

namespace mixture {
namespace {

using testing::Process;

// One documented metric: its role ("actor", "replay", ...), name, and the value before the
// role's first data ("-1", "0" or "=").
struct DocMetric {
  std::string role, name, before;
};

std::string Cell(const std::string& c) {
  std::string s;
  for (char ch : c) if (ch != '`' && ch != ' ') s += ch;
  return s;
}

// The rows of the table in docs/protocol.md's Metrics section.
std::vector<DocMetric> DocumentedMetrics() {
  std::ifstream in(MIXTURE_SOURCE_DIR "/docs/protocol.md");
  std::vector<DocMetric> out;
  std::string line;
  bool in_section = false;
  while (std::getline(in, line)) {
    if (line.rfind("## ", 0) == 0) in_section = line == "## Metrics";
    if (!in_section || line.rfind("| `", 0) != 0) continue;
    std::vector<std::string> cells;
    std::stringstream ss(line.substr(1));
    std::string c;
    while (std::getline(ss, c, '|')) cells.push_back(c);
    if (cells.size() < 3) continue;
    std::string source = Cell(cells[0]);
    source = source.substr(0, source.find('/'));
    out.push_back({source, Cell(cells[1]), Cell(cells[2])});
  }
  return out;
}

// Every Metrics sample of a run: each source's first values, the names it ever sent, and its
// latest values.
class Recorder {
 public:
  explicit Recorder(const dds::Participant& p) : watch_(p) {
    watch_.OnSample([this](const std::string& source, const std::map<std::string, double>& values) {
      first_.emplace(source, values);
      for (const auto& [k, v] : values) names_[source].insert(k);
      if (on_sample_) on_sample_(source, values);
    });
  }
  template <typename Pred>
  bool WaitFor(double seconds, Pred pred) {
    return watch_.WaitFor(seconds, pred);
  }
  bool Has(const std::string& source) const { return names_.count(source) > 0; }
  double Latest(const std::string& source, const std::string& name) { return watch_.Get(source, name, -12345); }
  const std::map<std::string, double>& First(const std::string& source) { return first_[source]; }
  const std::set<std::string>& Names(const std::string& source) { return names_[source]; }
  std::function<void(const std::string&, const std::map<std::string, double>&)> on_sample_;

 private:
  testing::MetricsWatch watch_;
  std::map<std::string, std::map<std::string, double>> first_;
  std::map<std::string, std::set<std::string>> names_;
};

std::vector<std::string> RoleArgs(const std::string& role, const std::string& run,
                                  std::vector<std::string> more) {
  std::vector<std::string> a = {role, "--run-id", run};
  a.insert(a.end(), more.begin(), more.end());
  return a;
}

TEST(ProtocolContract, MetricsAreTheDocumentedOnesAndTheLearnerKeepsItsLastLosses) {
  testing::UseLoopbackProfile();
  const std::vector<DocMetric> doc = DocumentedMetrics();
  ASSERT_GT(doc.size(), 60u) << "the Metrics table of docs/protocol.md was not found";
  const std::string dir = testing::TempDir("contract");
  core::TrainerConfig c = *core::ReferenceTrainerConfig("pp_easy", core::Method::kMixture);
  c.iterations = 2;
  c.eval_episodes = 10;
  c.demo_steps = 2000;
  ASSERT_TRUE(run::WriteRunConfig(c, dir).ok());
  auto spec = *core::MakeEnvSpec("pp_easy");
  const auto demos = run::PrepareDemoFile(c, spec, dir);
  ASSERT_TRUE(demos.ok()) << demos.status().ToString();
  const std::string run = testing::UniqueRunId("contract"), bin = MIXTURE_BIN, cfg = dir + "/config.pbtxt";
  auto p = *dds::Participant::Create(-1, dds::RunPartition(run));
  Recorder rec(*p);
  auto control = *dds::Writer<mixture_msg_Control>::Create(*p);

  // Replay, actor and eval first: without a learner there are no weights, so everything they
  // send is "before the first data".
  Process replay(bin, RoleArgs("replay", run, {"--config", cfg, "--demos", *demos}), dir + "/replay.log");
  Process actor(bin, RoleArgs("actor", run, {"--config", cfg, "--id", "0", "--envs", "4"}), dir + "/actor.log");
  Process eval(bin, RoleArgs("eval", run, {"--dir", dir}), dir + "/eval.log");
  ASSERT_TRUE(rec.WaitFor(60, [&] { return rec.Has("replay/0") && rec.Has("actor/0") && rec.Has("eval/0"); }))
      << replay.log_text() << actor.log_text() << eval.log_text();
  Process learner(bin, RoleArgs("learner", run, {"--dir", dir}), dir + "/learner.log");
  ASSERT_TRUE(rec.WaitFor(60, [&] { return rec.Has("learner/0"); })) << learner.log_text();
  EXPECT_EQ(rec.First("learner/0").at("iteration"), 0) << "the learner's first sample is before its first iteration";

  // The run to its end; the learner's samples after its last iteration keep that iteration's
  // values (the first sample with done = 1 is the one published with the last iteration).
  std::map<std::string, double> at_last_iteration;
  rec.on_sample_ = [&](const std::string& source, const std::map<std::string, double>& v) {
    if (source == "learner/0" && v.count("done") && v.at("done") == 1 && at_last_iteration.empty()) {
      at_last_iteration = v;
    }
  };
  ASSERT_TRUE(rec.WaitFor(300, [&] {
    return rec.Latest("learner/0", "done") == 1 && rec.Latest("eval/0", "evaluated_version") >= 2;
  })) << learner.log_text() << eval.log_text();
  ASSERT_FALSE(at_last_iteration.empty());
  const auto t_done = std::chrono::steady_clock::now();
  rec.WaitFor(1.5, [&] { return std::chrono::steady_clock::now() - t_done > std::chrono::seconds(1); });
  rec.on_sample_ = nullptr;
  for (const char* loss : {"policy_loss", "value_loss", "discriminator_loss", "iteration_seconds",
                           "steps_per_second", "rollout_length", "policy_lag"}) {
    EXPECT_EQ(rec.Latest("learner/0", loss), at_last_iteration.at(loss)) << loss << " changed after the last iteration";
  }
  EXPECT_GT(rec.Latest("learner/0", "value_loss"), 0) << "kept, not zeroed";
  EXPECT_GT(rec.Latest("learner/0", "iteration_seconds"), 0);

  // The documented names are exactly the published ones; -1 and 0 before the first data.
  for (const std::string role : {"actor", "replay", "learner", "eval"}) {
    SCOPED_TRACE(role);
    const std::string source = role + "/0";
    std::set<std::string> documented;
    for (const DocMetric& m : doc) {
      if (m.role != role) continue;
      documented.insert(m.name);
      EXPECT_TRUE(rec.Names(source).count(m.name)) << m.name << " is documented but never sent";
      const auto& first = rec.First(source);
      if (m.before == "=" || !first.count(m.name)) continue;
      EXPECT_EQ(first.at(m.name), std::stod(m.before)) << m.name << " before the first data";
    }
    for (const std::string& name : rec.Names(source)) {
      EXPECT_TRUE(documented.count(name)) << name << " is sent but not documented";
    }
  }

  mixture_msg_Control stop{};
  stop.generation = dds::NowNs();
  stop.command = mixture_msg_COMMAND_STOP;
  ASSERT_TRUE(control.Write(stop).ok());
  EXPECT_EQ(learner.Wait(60), 0) << learner.log_text();
  EXPECT_EQ(replay.Wait(30), 0) << replay.log_text();
  EXPECT_EQ(actor.Wait(30), 0) << actor.log_text();
  EXPECT_EQ(eval.Wait(30), 0) << eval.log_text();
}

// Keys of every object of `text`, each object's keys checked for repeats (nlohmann's parser
// itself keeps the last of two equal keys silently).
std::vector<std::string> RepeatedKeys(const std::string& text) {
  std::vector<std::set<std::string>> open;
  std::vector<std::string> repeated;
  const nlohmann::json parsed = nlohmann::json::parse(text, [&](int, nlohmann::json::parse_event_t e, nlohmann::json& j) {
    if (e == nlohmann::json::parse_event_t::object_start) open.emplace_back();
    if (e == nlohmann::json::parse_event_t::object_end) open.pop_back();
    if (e == nlohmann::json::parse_event_t::key && !open.back().insert(j.get<std::string>()).second) {
      repeated.push_back(j.get<std::string>());
    }
    return true;
  });
  EXPECT_TRUE(parsed.is_object()) << text;
  return repeated;
}

TEST(ProtocolContract, TopJsonWritesNoKeyTwice) {
  testing::UseLoopbackProfile();
  EXPECT_EQ(RepeatedKeys(R"({"a": {"x": 1, "x": 2}})"), std::vector<std::string>{"x"}) << "the check itself";
  const std::string dir = testing::TempDir("top_json"), run = testing::UniqueRunId("topjson");
  auto p = *dds::Participant::Create(-1, dds::RunPartition(run));
  auto writer = *dds::Writer<mixture_msg_Metrics>::Create(*p);
  // A source whose metric names collide with the header's keys (the learner really sends
  // wall_seconds; the others an outside publisher could send).
  dds::MetricsMessage m("learner", "0");
  m.Set("wall_seconds", 12.5).Set("role", 1).Set("step", 2).Set("sent_wall_seconds", 3)
      .Set("metric:step", 4).Set("iteration", 7);
  Process top(MIXTURE_BIN, {"top", "--run-id", run, "--once", "--json", "--wait", "2"}, dir + "/top.json");
  int rc = -1;  // Metrics are best-effort: the sample again every 100 ms while top listens
  for (int i = 0; i < 300 && rc == -1; ++i) {
    (void)writer.Write(m.Build(7));
    rc = top.Wait(0.1);
  }
  const std::string json = top.log_text();
  ASSERT_EQ(rc, 0) << json;
  ASSERT_NE(json.find("learner/0"), std::string::npos) << json;
  EXPECT_TRUE(RepeatedKeys(json).empty()) << json;
  const nlohmann::json o = nlohmann::json::parse(json).at("learner/0");
  EXPECT_EQ(o.at("role"), "learner");
  EXPECT_EQ(o.at("step"), 7);
  EXPECT_GT(o.at("sent_wall_seconds").get<double>(), 1e9) << "the sender's clock, not the metric";
  EXPECT_EQ(o.at("wall_seconds"), 12.5);
  EXPECT_EQ(o.at("metric:role"), 1);
  EXPECT_EQ(o.at("metric:step"), 2);
  EXPECT_EQ(o.at("metric:sent_wall_seconds"), 3);
  EXPECT_EQ(o.at("metric:metric:step"), 4);
  EXPECT_EQ(o.at("iteration"), 7);
}

}  // namespace
}  // namespace mixture
