// `study report` end to end on a small fake study: 3 participants x 2 conditions x 2 levels,
// round files from the sfc_easy heuristic written as HUMAN demonstrations. The expected table
// values are worked out by hand from the numbers below (see the comments); p-values of the
// tests on these numbers were printed by R 4.2 (t.test / wilcox.test, paired = TRUE).
#include "study/report.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/file_util.h"
#include "envs/demos/demo_gen.h"
#include "envs/demos/demo_io.h"
#include "envs/heuristics/kmeans.h"
#include "study/participant.h"
#include "study/plot.h"
#include "study/training_sets.h"

namespace mixture::study {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

struct FakeRound {
  const char* condition;
  const char* level;
  int round;
  bool practice;
  bool won;
  double score;
  int extinguished;
  double seconds_per_step;
};

struct FakeParticipant {
  const char* id;
  std::vector<double> tlx_nocomm, tlx_withcomm;  // mental .. frustration
  std::vector<int> sus_nocomm, sus_withcomm;
  std::vector<FakeRound> rounds;
};

// Raw TLX: p01 25 / 45, p02 16.667 / 50, p03 33.333 / 63.333; SUS: p01 80 / 50, p02 100 / 75,
// p03 80 / 35 (noComm / withComm).
const std::vector<FakeParticipant> kParticipants = {
    {"p01", {35, 10, 40, 20, 30, 15}, {70, 20, 60, 40, 50, 30},
     {4, 2, 4, 1, 5, 2, 4, 2, 4, 2}, {3, 3, 3, 3, 3, 3, 3, 3, 3, 3},
     {{"noComm", "easy", 0, true, true, 999, 9, 9.0},  // practice: in no table, no training set
      {"noComm", "easy", 0, false, true, 40, 3, 1.5},
      {"noComm", "easy", 1, false, false, 20, 1, 2.5},  // p01 noComm easy: 30, 2, 2.0
      {"withComm", "easy", 0, false, false, 10, 1, 4.0},
      {"noComm", "hard", 0, false, true, 50, 4, 2.0},
      {"withComm", "hard", 0, false, false, 15, 2, 5.0}}},
    {"p02", {20, 5, 30, 10, 25, 10}, {60, 30, 70, 50, 40, 50},
     {5, 1, 5, 1, 5, 1, 5, 1, 5, 1}, {4, 2, 4, 2, 4, 2, 4, 2, 4, 2},
     {{"noComm", "easy", 0, false, true, 45, 3, 1.2},
      {"withComm", "easy", 0, false, true, 35, 3, 3.0},
      {"noComm", "hard", 0, false, false, 30, 2, 1.8},
      {"withComm", "hard", 0, false, false, 5, 1, 4.5}}},
    {"p03", {40, 20, 50, 30, 35, 25}, {80, 40, 75, 60, 70, 55},
     {4, 1, 4, 2, 4, 2, 4, 1, 4, 2}, {2, 4, 3, 3, 2, 4, 3, 3, 2, 4},
     {{"noComm", "easy", 0, false, true, 38, 3, 1.4},
      {"withComm", "easy", 0, false, false, 12, 2, 3.6},
      {"noComm", "hard", 0, false, true, 42, 5, 2.2},
      {"withComm", "hard", 0, false, true, 25, 4, 4.2}}},
};

json Tlx(const std::vector<double>& v) {
  json j;
  for (int i = 0; i < kTlxSubscales; ++i) j[kTlxSubscaleNames[i]] = v[i];
  return j;
}

std::string RoundFile(const FakeRound& r) {
  return std::string(r.condition) + "_" + r.level + "_" + (r.practice ? "p" : "r") +
         std::to_string(r.round) + ".demo";
}

json ParticipantJson(const FakeParticipant& p) {
  json rounds = json::array();
  for (const FakeRound& r : p.rounds) {
    rounds.push_back({{"condition", r.condition}, {"level", r.level}, {"round", r.round},
                      {"practice", r.practice}, {"file", RoundFile(r)}, {"won", r.won},
                      {"steps", 20}, {"score", r.score}, {"fires_found", r.extinguished + 1},
                      {"fires_extinguished", r.extinguished},
                      {"seconds_per_step", r.seconds_per_step}});
  }
  return {{"id", p.id},
          {"order", {{{"condition", "noComm"}, {"level", "easy"}},
                     {{"condition", "withComm"}, {"level", "hard"}}}},
          {"demographics", {{"age", "25-34"}, {"gaming", "weekly"}}},
          {"rounds", rounds},
          {"questionnaires",
           {{"noComm", {{"tlx", Tlx(p.tlx_nocomm)}, {"sus", p.sus_nocomm}}},
            {"withComm", {{"tlx", Tlx(p.tlx_withcomm)}, {"sus", p.sus_withcomm}}}}},
          {"done", true}};
}

// Reads a CSV into rows of fields (no quoted fields in these files).
std::vector<std::vector<std::string>> ReadCsv(const std::string& path) {
  auto text = ReadFile(path);
  EXPECT_TRUE(text.ok()) << text.status().ToString();
  std::vector<std::vector<std::string>> rows;
  std::istringstream in(text.ok() ? *text : "");
  for (std::string line; std::getline(in, line);) {
    std::vector<std::string> row;
    std::istringstream fields(line);
    for (std::string f; std::getline(fields, f, ',');) row.push_back(f);
    rows.push_back(row);
  }
  return rows;
}

// The row of a CSV whose first fields equal `key`, as column name -> value.
std::map<std::string, std::string> Row(const std::string& path,
                                       const std::vector<std::string>& key) {
  const auto rows = ReadCsv(path);
  std::map<std::string, std::string> out;
  for (size_t r = 1; r < rows.size(); ++r) {
    if (!std::equal(key.begin(), key.end(), rows[r].begin())) continue;
    for (size_t c = 0; c < rows[0].size() && c < rows[r].size(); ++c) out[rows[0][c]] = rows[r][c];
    return out;
  }
  ADD_FAILURE() << "no row " << key[0] << " in " << path;
  return out;
}

double Num(const std::map<std::string, std::string>& row, const std::string& column) {
  auto it = row.find(column);
  if (it == row.end()) {
    ADD_FAILURE() << "no column " << column;
    return 0;
  }
  return std::stod(it->second);
}

class StudyReportTest : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::path(::testing::TempDir()) / ("study_report_" + std::to_string(::getpid()));
    fs::remove_all(root_);
    study_ = (root_ / "study").string();
    auto spec = core::MakeEnvSpec("sfc_easy");
    ASSERT_TRUE(spec.ok()) << spec.status().ToString();
    spec_ = *spec;
    uint64_t seed = 1;
    for (const FakeParticipant& p : kParticipants) {
      const fs::path dir = fs::path(study_) / "participants" / p.id;
      ASSERT_TRUE(MakeDirs(dir.string()).ok());
      ASSERT_TRUE(WriteFileAtomically((dir / "participant.json").string(),
                                      ParticipantJson(p).dump(2)).ok());
      for (const FakeRound& r : p.rounds) {
        WriteRound((dir / RoundFile(r)).string(), p.id, r, seed++, spec_);
      }
    }
  }
  void TearDown() override { fs::remove_all(root_); }

  // One heuristic episode written as participant `id`'s round `r` (with K-means messages in
  // the withComm condition, as a withComm recording carries messages).
  static void WriteRound(const std::string& path, const std::string& id, const FakeRound& r,
                         uint64_t seed, const std::shared_ptr<const core::EnvSpec>& spec) {
    auto episodes = envs::GenerateDemos(spec, 1, seed);
    ASSERT_TRUE(episodes.ok()) << episodes.status().ToString();
    ASSERT_EQ(episodes->size(), 1u);
    const bool comm = std::string(r.condition) == kWithComm;
    if (comm) {
      ASSERT_TRUE(envs::AddHeuristicComm(*spec, &*episodes, seed).ok());
    }
    auto header = envs::MakeDemoHeader(*spec, proto::DEMO_SOURCE_HUMAN, "record", seed,
                                       comm ? core::kCommSize : 0);
    header.set_participant(id);
    header.set_condition(r.condition);
    header.set_level(r.level);
    ASSERT_TRUE(envs::WriteDemoFile(path, header, *episodes).ok());
  }

  ReportOptions Options(const std::string& out) const {
    ReportOptions o;
    o.study_dir = study_;
    o.out_dir = (root_ / out).string();
    o.plots = fs::exists("/usr/bin/gnuplot");
    return o;
  }

  int64_t Episodes(const std::string& out, const std::string& name) const {
    const std::string path = (root_ / out / "demos" / name).string();
    if (!fs::exists(path)) return 0;
    auto demos = envs::ReadDemoFile(path);
    EXPECT_TRUE(demos.ok()) << demos.status().ToString();
    return demos.ok() ? static_cast<int64_t>(demos->episodes.size()) : -1;
  }

  // Rewrites p02's participant.json through `edit` and returns the report's error.
  std::string TamperedError(const std::function<void(json*)>& edit) const {
    json j = ParticipantJson(kParticipants[1]);
    edit(&j);
    EXPECT_TRUE(WriteFileAtomically(
                    (fs::path(study_) / "participants" / "p02" / "participant.json").string(),
                    j.dump()).ok());
    auto r = WriteStudyReport(Options("tampered"));
    EXPECT_FALSE(r.ok());
    return r.ok() ? "" : r.status().message();
  }

  fs::path root_;
  std::string study_;
  std::shared_ptr<const core::EnvSpec> spec_;
};

TEST_F(StudyReportTest, TablesAndTestsMatchHandComputedValues) {
  auto summary = WriteStudyReport(Options("out"));
  ASSERT_TRUE(summary.ok()) << summary.status().ToString();
  EXPECT_EQ(summary->participants, 3);
  const std::string out = (root_ / "out").string();

  // TLX noComm: 25, 16.667, 33.333 -> mean 25, sd 25/3; withComm 45, 50, 63.333 -> mean
  // 158.333 / 3. SUS noComm 80, 100, 80 -> 86.667, sd 11.547; withComm 50, 75, 35 -> 53.333.
  auto qn = Row(out + "/questionnaires.csv", {"noComm"});
  EXPECT_EQ(qn["participants"], "3");
  EXPECT_NEAR(Num(qn, "tlx_mean"), 25, 1e-9);
  EXPECT_NEAR(Num(qn, "tlx_std"), 25.0 / 3, 1e-8);
  EXPECT_NEAR(Num(qn, "mental_mean"), (35 + 20 + 40) / 3.0, 1e-8);
  EXPECT_NEAR(Num(qn, "sus_mean"), 260.0 / 3, 1e-8);
  EXPECT_NEAR(Num(qn, "sus_std"), std::sqrt((2 * 6.6666666667 * 6.6666666667 +
                                             13.333333333 * 13.333333333) / 2), 1e-6);
  auto qw = Row(out + "/questionnaires.csv", {"withComm"});
  EXPECT_NEAR(Num(qw, "tlx_mean"), (45 + 50 + 190.0 / 3) / 3, 1e-8);
  EXPECT_NEAR(Num(qw, "sus_mean"), 160.0 / 3, 1e-8);

  // noComm easy: p01 (40 + 20) / 2 = 30, p02 45, p03 38 -> score 37.667; tasks 2, 3, 3;
  // time per step 2.0, 1.2, 1.4; 4 rounds, 3 won. The practice round counts nowhere.
  auto ne = Row(out + "/performance.csv", {"noComm", "easy"});
  EXPECT_EQ(ne["participants"], "3");
  EXPECT_EQ(ne["rounds"], "4");
  EXPECT_NEAR(Num(ne, "score_mean"), 113.0 / 3, 1e-8);
  EXPECT_NEAR(Num(ne, "tasks_mean"), 8.0 / 3, 1e-8);
  EXPECT_NEAR(Num(ne, "seconds_per_step_mean"), 4.6 / 3, 1e-8);
  EXPECT_NEAR(Num(ne, "win_rate"), 0.75, 1e-12);
  // withComm hard: scores 15, 5, 25 -> 15, sd 10; 1 of 3 won.
  auto wh = Row(out + "/performance.csv", {"withComm", "hard"});
  EXPECT_NEAR(Num(wh, "score_mean"), 15, 1e-9);
  EXPECT_NEAR(Num(wh, "score_std"), 10, 1e-9);
  EXPECT_NEAR(Num(wh, "win_rate"), 1.0 / 3, 1e-9);

  // TLX paired t on noComm - withComm = -20, -33.333, -30 (R: t = -6.9337, df = 2,
  // p = 0.02017275); relative change (25 - 52.778) / 52.778 = -52.6 %.
  auto t = Row(out + "/tests.csv", {"tlx", "all", "paired_t"});
  EXPECT_EQ(t["n"], "3");
  EXPECT_NEAR(Num(t, "value"), -6.933752, 1e-5);
  EXPECT_NEAR(Num(t, "df1"), 2, 0);
  EXPECT_NEAR(Num(t, "p"), 0.02017275, 1e-8);
  EXPECT_NEAR(Num(t, "effect_value"), -6.933752 / std::sqrt(3.0), 1e-5);
  EXPECT_NEAR(Num(t, "change_percent"), 100 * (25 - 475.0 / 9) / (475.0 / 9), 1e-6);
  EXPECT_EQ(Row(out + "/tests.csv", {"sus", "all", "shapiro_wilk_differences"})["statistic"],
            "W");
  EXPECT_EQ(Row(out + "/tests.csv", {"tlx", "all", "levene_mean"})["df2"], "4");
  // Score easy: differences 30 - 10, 45 - 35, 38 - 12 all positive: V = 6, exact
  // p = 2 / 2^3 = 0.25.
  auto w = Row(out + "/tests.csv", {"score", "easy", "wilcoxon_signed_rank"});
  EXPECT_EQ(w["value"], "6");
  EXPECT_NEAR(Num(w, "p"), 0.25, 1e-12);
  EXPECT_EQ(w["note"], "exact");
  // Over both levels, 6 pairs, all positive: V = 21, exact p = 2 / 64.
  EXPECT_NEAR(Num(Row(out + "/tests.csv", {"score", "all", "wilcoxon_signed_rank"}), "p"),
              2.0 / 64, 1e-12);

  // Per participant: p02's questionnaire row.
  auto pq = Row(out + "/participant_questionnaires.csv", {"p02", "true", "withComm"});
  EXPECT_NEAR(Num(pq, "sus"), 75, 0);

  auto md = ReadFile(out + "/report.md");
  ASSERT_TRUE(md.ok());
  EXPECT_NE(md->find("| noComm | 3 | 25.00 ± 8.33 |"), std::string::npos) << *md;
  EXPECT_NE(md->find("-52.6 %"), std::string::npos);
  if (Options("out").plots) {
    for (const char* png : {"fig4_workload_sus.png", "fig5_performance.png"}) {
      auto bytes = ReadFile(out + "/" + png);
      ASSERT_TRUE(bytes.ok());
      EXPECT_EQ(bytes->substr(1, 3), "PNG");
    }
  }
}

TEST_F(StudyReportTest, TrainingSetsMergeRoundsWithFilters) {
  ASSERT_TRUE(WriteStudyReport(Options("all")).ok());
  EXPECT_EQ(Episodes("all", "easy_nocomm.demo"), 4);  // p01 r0, r1, p02, p03 (not p01's p0)
  EXPECT_EQ(Episodes("all", "easy_withcomm.demo"), 3);
  EXPECT_EQ(Episodes("all", "hard_nocomm.demo"), 3);
  EXPECT_EQ(Episodes("all", "hard_withcomm.demo"), 3);
  auto merged = envs::ReadDemoFile((root_ / "all" / "demos" / "easy_withcomm.demo").string());
  ASSERT_TRUE(merged.ok());
  EXPECT_EQ(merged->header.participant(), "");
  EXPECT_EQ(merged->header.condition(), "withComm");
  EXPECT_EQ(merged->header.source(), proto::DEMO_SOURCE_HUMAN);
  EXPECT_TRUE(merged->header.with_comm());
  EXPECT_EQ(merged->header.preset(), "sfc_easy");

  ReportOptions wins = Options("wins");
  wins.wins_only = true;
  ASSERT_TRUE(WriteStudyReport(wins).ok());
  EXPECT_EQ(Episodes("wins", "easy_nocomm.demo"), 3);  // p01 r0, p02, p03
  EXPECT_EQ(Episodes("wins", "easy_withcomm.demo"), 1);  // p02
  EXPECT_EQ(Episodes("wins", "hard_nocomm.demo"), 2);    // p01, p03
  EXPECT_EQ(Episodes("wins", "hard_withcomm.demo"), 1);  // p03

  ReportOptions rated = Options("rated");
  rated.ratings_file = (root_ / "ratings.json").string();
  ASSERT_TRUE(WriteFileAtomically(rated.ratings_file, R"({"p01": 4, "p02": 2, "p03": 5})").ok());
  rated.min_rating = 3;
  ASSERT_TRUE(WriteStudyReport(rated).ok());
  EXPECT_EQ(Episodes("rated", "easy_nocomm.demo"), 3);  // p01 r0, r1, p03
  EXPECT_EQ(Episodes("rated", "hard_withcomm.demo"), 2);
  // The statistics still use every participant.
  EXPECT_EQ(Row((root_ / "rated" / "questionnaires.csv").string(), {"noComm"})["participants"],
            "3");
}

TEST_F(StudyReportTest, TrainingSetOfAnotherPresetIsRefusedNamingTheFile) {
  const FakeRound& r = kParticipants[2].rounds[3];  // p03 withComm hard
  auto pp = core::MakeEnvSpec("pp_easy");
  ASSERT_TRUE(pp.ok());
  const std::string file = (fs::path(study_) / "participants" / "p03" / RoundFile(r)).string();
  WriteRound(file, "p03", r, 99, *pp);
  auto report = WriteStudyReport(Options("mixed"));
  ASSERT_FALSE(report.ok());
  EXPECT_NE(report.status().message().find(file), std::string::npos)
      << report.status().message();
  EXPECT_NE(report.status().message().find("pp_easy"), std::string::npos);
}

TEST_F(StudyReportTest, TamperedParticipantJsonIsRefusedNamingTheField) {
  std::string m = TamperedError([](json* j) { (*j)["questionnaires"]["noComm"]["sus"][3] = 6; });
  EXPECT_NE(m.find("p02/participant.json: questionnaires.noComm.sus[3]: 6 is not an answer 1-5"),
            std::string::npos) << m;
  m = TamperedError([](json* j) { (*j)["questionnaires"]["withComm"]["tlx"]["effort"] = 103; });
  EXPECT_NE(m.find("questionnaires.withComm.tlx.effort: 103 outside [0, 100]"),
            std::string::npos) << m;
  m = TamperedError([](json* j) { (*j)["id"] = "p/2"; });
  EXPECT_NE(m.find("p02/participant.json: id: \"p/2\" is not 1 to 32 characters"),
            std::string::npos) << m;
  m = TamperedError([](json* j) { (*j)["id"] = "p03"; });
  EXPECT_NE(m.find("is not its folder's name"), std::string::npos) << m;
  m = TamperedError([](json* j) { (*j)["rounds"][1]["file"] = "../../p01/x.demo"; });
  EXPECT_NE(m.find("rounds[1].file"), std::string::npos) << m;
  m = TamperedError([](json* j) { (*j)["rounds"][0]["score"] = "high"; });
  EXPECT_NE(m.find("rounds[0].score: expected a number, got string"), std::string::npos) << m;
  m = TamperedError([](json* j) { (*j)["rounds"][2]["condition"] = "both"; });
  EXPECT_NE(m.find("rounds[2].condition: \"both\" is not noComm or withComm"),
            std::string::npos) << m;
  m = TamperedError([](json* j) { j->erase("done"); });
  EXPECT_NE(m.find("done: missing"), std::string::npos) << m;
}

// Between the TLX and the SUS form study serve saves "sus" as ten zeros: that questionnaire
// counts for TLX, not for SUS (p02 withComm: SUS over p01, p03 = (50 + 35) / 2).
TEST_F(StudyReportTest, UnansweredSusFormCountsForTlxOnly) {
  for (const json& sus : {json(std::vector<int>(10, 0)), json(nullptr)}) {
    json j = ParticipantJson(kParticipants[1]);
    j["questionnaires"]["withComm"]["sus"] = sus;
    j["done"] = false;
    ASSERT_TRUE(WriteFileAtomically(
                    (fs::path(study_) / "participants" / "p02" / "participant.json").string(),
                    j.dump()).ok());
    ASSERT_TRUE(WriteStudyReport(Options("partial")).ok());
    const std::string csv = (root_ / "partial" / "questionnaires.csv").string();
    auto qw = Row(csv, {"withComm"});
    EXPECT_EQ(qw["participants"], "3");
    EXPECT_EQ(qw["sus_participants"], "2");
    EXPECT_NEAR(Num(qw, "sus_mean"), 42.5, 1e-12);
    EXPECT_NEAR(Num(qw, "tlx_mean"), (45 + 50 + 190.0 / 3) / 3, 1e-8);
    EXPECT_EQ(Row((root_ / "partial" / "tests.csv").string(), {"sus", "all", "paired_t"})["n"],
              "2");
  }
}

TEST(StudyPlotTest, GnuplotStringsAreEscaped) {
  EXPECT_EQ(GnuplotString("it's"), "'it''s'");
  EXPECT_EQ(GnuplotString("a\nset output '/etc/x'"), "'a set output ''/etc/x'''");
  BarPanel panel{"T'", "y", {"easy\"\n"}, {{"noComm", {1}, {0.5}}}};
  const std::string script = BarChartScript({panel}, 100, 100);
  EXPECT_NE(script.find("set title 'T'''"), std::string::npos) << script;
  EXPECT_NE(script.find("\"easy__\" 1 0.5"), std::string::npos) << script;
  EXPECT_EQ(script.find("set output"), std::string::npos);  // the PNG goes to stdout
}

TEST(StudyPlotTest, RunProgramReportsAMissingProgram) {
  auto r = RunProgram({"/nonexistent/gnuplot"}, "plot 1\n");
  EXPECT_EQ(r.status().code(), StatusCode::kNotFound) << r.status().ToString();
  auto cat = RunProgram({"cat"}, std::string(200000, 'x'));  // more than a pipe's buffer
  ASSERT_TRUE(cat.ok()) << cat.status().ToString();
  EXPECT_EQ(cat->size(), 200000u);
}

// Issue 32 §1: in tick mode every round's time per step is the tick, so that measure is listed
// but not tested ("constant by construction"); the decision time and the share of robots left
// without a choice, from the rounds' choice times, are what the report tests.
TEST_F(StudyReportTest, DecisionTimesAreTestedAndAConstantMeasureIsNot) {
  for (size_t k = 0; k < kParticipants.size(); ++k) {
    json j = ParticipantJson(kParticipants[k]);
    for (json& r : j["rounds"]) {
      const bool comm = r["condition"] == "withComm";
      r["seconds_per_step"] = 2.0 + 1e-5 * static_cast<double>(k);  // the tick, up to float rounding
      r["decision_seconds"] = (comm ? 1.5 : 1.0) + 0.1 * static_cast<double>(k);
      r["unchosen_share"] = comm ? 0.25 : 0.0;
      r["away_seconds"] = 8.8;
    }
    ASSERT_TRUE(WriteFileAtomically(
                    (fs::path(study_) / "participants" / kParticipants[k].id / "participant.json").string(),
                    j.dump()).ok());
  }
  const std::string out = (root_ / "tick").string();
  auto summary = WriteStudyReport(Options("tick"));
  ASSERT_TRUE(summary.ok()) << summary.status().ToString();
  auto constant = Row(out + "/tests.csv", {"seconds_per_step", "all", "not_tested"});
  EXPECT_NE(constant["note"].find("constant by construction"), std::string::npos) << constant["note"];
  EXPECT_EQ(constant["p"], "NA");
  // noComm 1.0 / 1.1 / 1.2 against withComm 1.5 / 1.6 / 1.7 at each level: all 6 pairs
  // negative (all -0.5: ties, so the normal approximation), V = 0.
  auto d = Row(out + "/tests.csv", {"decision_seconds", "all", "wilcoxon_signed_rank"});
  EXPECT_EQ(d["value"], "0");
  EXPECT_LT(Num(d, "p"), 0.05);
  EXPECT_EQ(Row(out + "/tests.csv", {"unchosen_share", "all", "wilcoxon_signed_rank"})["value"], "0");
  auto ne = Row(out + "/performance.csv", {"noComm", "easy"});
  EXPECT_NEAR(Num(ne, "decision_seconds_mean"), 1.1, 1e-9);
  EXPECT_NEAR(Num(ne, "unchosen_share_mean"), 0.0, 0);
}

// Issue 32 §1, report hygiene: a participant's free text is escaped and, unless asked for, kept
// out of report.md; a participant who joined but never played is in no count and is named.
TEST_F(StudyReportTest, FreeTextIsEscapedOrLeftOutAndIdleParticipantsAreListed) {
  json j = ParticipantJson(kParticipants[0]);
  j["demographics"]["comment"] = "<script>alert(1)</script> | **loud**";
  ASSERT_TRUE(WriteFileAtomically((fs::path(study_) / "participants" / "p01" / "participant.json").string(),
                                  j.dump()).ok());
  json idle = ParticipantJson(kParticipants[1]);
  idle["id"] = "p09", idle["rounds"] = json::array(), idle["questionnaires"] = json::object(), idle["done"] = false;
  ASSERT_TRUE(MakeDirs((fs::path(study_) / "participants" / "p09").string()).ok());
  ASSERT_TRUE(WriteFileAtomically((fs::path(study_) / "participants" / "p09" / "participant.json").string(),
                                  idle.dump()).ok());
  // The protocol: age and gaming are multiple choice, comment is free text.
  ASSERT_TRUE(WriteFileAtomically(study_ + "/protocol.pbtxt",
                                  "name: \"t\"\nlevels { name: \"easy\" preset: \"sfc_easy\" }\n"
                                  "demographics { name: \"age\" label: \"Age\" choices: \"25-34\" }\n"
                                  "demographics { name: \"gaming\" label: \"Games\" choices: \"weekly\" }\n"
                                  "demographics { name: \"comment\" label: \"Anything else?\" }\n").ok());
  ReportOptions o = Options("hygiene");
  o.plots = false;
  ASSERT_TRUE(WriteStudyReport(o).ok());
  std::string md = *ReadFile((root_ / "hygiene" / "report.md").string());
  EXPECT_EQ(md.find("alert"), std::string::npos) << md;
  EXPECT_NE(md.find("free-text answers (comment)"), std::string::npos) << md;
  EXPECT_NE(md.find("- gaming: weekly (3)"), std::string::npos) << md;
  EXPECT_NE(md.find("Participants: 3 who played"), std::string::npos) << md;
  EXPECT_NE(md.find("Joined but never played a round (in no count, table or test): p09."), std::string::npos) << md;
  EXPECT_NE(md.find("| Decision time per step (s) |"), std::string::npos) << md;
  o.free_text = true;
  ASSERT_TRUE(WriteStudyReport(o).ok());
  md = *ReadFile((root_ / "hygiene" / "report.md").string());
  EXPECT_EQ(md.find("<script>"), std::string::npos) << md;
  EXPECT_NE(md.find("&lt;script&gt;alert\\(1\\)&lt;/script&gt; \\| \\*\\*loud\\*\\* (1)"), std::string::npos) << md;
}

}  // namespace
}  // namespace mixture::study

namespace mixture::study {
namespace {

// The fuzzer's finding (tests/fuzz/findings-study/): a number past a double's range made the JSON
// parser throw out_of_range, which ParseParticipant did not catch (std::terminate in
// `study report`). Every such input is one refusal naming the file, and so is a ratings file.
TEST(StudyFiles, TheFuzzersFindingsAreRefusedNotFatal) {
  const std::string dir = std::string(MIXTURE_SOURCE_DIR) + "/tests/fuzz/findings-study";
  int files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    auto bytes = ReadFile(e.path().string());
    ASSERT_TRUE(bytes.ok());
    const std::string text = bytes->substr(1);  // the fuzz target's first byte picks the file
    auto p = ParseParticipant(text, "p/participant.json");
    EXPECT_FALSE(p.ok()) << e.path();
    EXPECT_NE(p.status().message().find("p/participant.json"), std::string::npos) << p.status().message();
    EXPECT_FALSE(ParseRatings(text, "r.json").ok());
    ++files;
  }
  EXPECT_GT(files, 0);
  auto big = ParseParticipant("{\"id\": 1e999999}", "q.json");
  ASSERT_FALSE(big.ok());
  EXPECT_NE(big.status().message().find("q.json"), std::string::npos);
}

}  // namespace
}  // namespace mixture::study
