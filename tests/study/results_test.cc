// `mixture results` (study/results.h): the table's numbers from fake run directories, the running
// seed, errors naming the file and field, the markdown block replacement, the archive round trip
// and the curves' PNG.
#include "study/results.h"

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "common/file_util.h"

namespace mixture::study {
namespace {

namespace fs = std::filesystem;

std::string Slurp(const fs::path& p) {
  auto s = ReadFile(p.string());
  return s.ok() ? *s : "";
}

void Write(const fs::path& p, const std::string& text) {
  ASSERT_TRUE(MakeDirs(p.parent_path().string()).ok());
  ASSERT_TRUE(WriteFileAtomically(p.string(), text).ok()) << p;
}

const char* kHeader =
    "iteration,env_steps,wall_seconds,policy_loss,eval_steps_to_win,eval_win_rate\n";

// A finished run: summary.json and metrics.csv with evaluations at iterations 0, 10, 20.
void FinishedRun(const fs::path& dir, int seed, double final_stw, const std::string& evals) {
  Write(dir / "summary.json",
        "{\"preset\": \"pp_easy\", \"method\": \"mixture\", \"seed\": " + std::to_string(seed) +
            ", \"iterations\": 20, \"env_steps\": " + std::to_string(1000 + 100 * seed) +
            ", \"wall_seconds\": " + std::to_string(60 * (seed + 1)) +
            ", \"steps_to_win_mean\": " + std::to_string(final_stw) +
            ", \"steps_to_win_std\": 0.5, \"win_rate\": " + (seed == 0 ? "0.9" : "0.8") +
            ", \"best_eval\": 9.5, \"best_iteration\": 20" +
            (seed == 1 ? ", \"commit\": \"abc1234\"" : "") + "}\n");
  Write(dir / "metrics.csv", std::string(kHeader) + evals);
}

class ResultsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::path(::testing::TempDir()) / ("results_" + std::to_string(::getpid()));
    fs::remove_all(root_);
    runs_ = root_ / "table1";
    // Seed 0: 10.0, seed 1: 12.0; their evaluations 20/16/11 and 20/14/13 at 0, 10, 20.
    FinishedRun(runs_ / "pp_easy_mixture_s0", 0, 10.0,
                "0,0,0,,20,0\n5,500,1,0.1,-1,-1\n10,600,2,0.1,16,0.5\n20,1000,3,0.1,11,0.9\n");
    FinishedRun(runs_ / "pp_easy_mixture_s1", 1, 12.0,
                "0,0,0,,20,0\n10,700,2,0.1,14,0.6\n15,900,2,0.1,,\n20,1100,3,0.1,13,0.8\n");
    Write(runs_ / "pp_easy_mixture_s2" / "config.pbtxt",
          "preset: \"pp_easy\"\nmethod: \"mixture\"\niterations: 200\nseed: 2\n");
    Write(runs_ / "pp_easy_mixture_s2" / "metrics.csv",
          std::string(kHeader) + "0,0,0,,20,0\n34,3000,1,0.1,,\n35,3100,1,0.1,,\n");
    Write(runs_ / "summaries.jsonl", "not a cell\n");
  }
  void TearDown() override { fs::remove_all(root_); }

  fs::path root_, runs_;
};

TEST(ResultsStats, StudentIntervalByHand) {
  // df = 1: the t distribution is Cauchy, t_0.975 = tan(0.475 pi); sd of {10, 12} = sqrt(2).
  SeedInterval two = MeanInterval95({10, 12});
  EXPECT_EQ(two.n, 2);
  EXPECT_DOUBLE_EQ(two.mean, 11);
  EXPECT_NEAR(two.half_width, std::tan(0.475 * M_PI) * std::sqrt(2.0) / std::sqrt(2.0), 1e-9);
  // df = 2: t_p = (2p - 1) / sqrt(2 p (1 - p)) in closed form, 4.3027 at p = 0.975.
  SeedInterval three = MeanInterval95({18.376, 17.313, 17.613});
  const double m = (18.376 + 17.313 + 17.613) / 3;
  const double sd = std::sqrt((std::pow(18.376 - m, 2) + std::pow(17.313 - m, 2) +
                               std::pow(17.613 - m, 2)) / 2);
  EXPECT_NEAR(three.mean, m, 1e-12);
  const double t2 = 0.95 / std::sqrt(2 * 0.975 * 0.025);
  EXPECT_NEAR(three.half_width, t2 * sd / std::sqrt(3.0), 1e-9);
  EXPECT_TRUE(std::isnan(MeanInterval95({10}).half_width));
}

TEST(ResultsStats, PaperTable) {
  EXPECT_EQ(PaperStepsToWin("pcp_medium", "mixture"), 17.27);
  EXPECT_EQ(PaperStepsToWin("fc_easy", "bc_dc"), 38.95);
  EXPECT_EQ(PaperStepsToWin("pp_hard", "marl"), 47.40);
  EXPECT_FALSE(PaperStepsToWin("pp_tiny", "mixture").has_value());
}

TEST_F(ResultsTest, TableFromRunDirectories) {
  auto cells = LoadCells({runs_.string()});
  ASSERT_TRUE(cells.ok()) << cells.status().ToString();
  ASSERT_EQ(cells->size(), 3u);
  const ResultCell& s0 = (*cells)[0];
  ASSERT_EQ(s0.curve.size(), 3u);  // -1 and empty eval columns are no evaluations
  EXPECT_EQ(s0.curve[1].iteration, 10);
  EXPECT_EQ(s0.curve[1].env_steps, 600);
  EXPECT_DOUBLE_EQ(s0.curve[2].steps_to_win, 11);
  EXPECT_EQ(s0.commit, "unknown");
  EXPECT_EQ((*cells)[1].commit, "abc1234");
  EXPECT_FALSE((*cells)[2].finished);
  EXPECT_EQ((*cells)[2].iterations, 35);

  const std::string md = ResultsMarkdown(*cells, {}, "");
  // mean 11, half-width tan(0.475 pi) = 12.706 (see above), each seed's value.
  EXPECT_NE(md.find("| pp_easy | mixture | 2 (0, 1); seed 2 running, iteration 35/200 | "
                    "**11.00** ± 12.71 (seeds: 10.00 / 12.00) | 11.16 | 0.850 | 20 | 1,050 | "
                    "1.0/2.0 min | unknown, abc1234 |"),
            std::string::npos)
      << md;
}

TEST_F(ResultsTest, OneSeedHasNoInterval) {
  auto cells = LoadCells({(runs_ / "pp_easy_mixture_s0").string()});
  ASSERT_TRUE(cells.ok()) << cells.status().ToString();
  EXPECT_NE(ResultsMarkdown(*cells, {}, "").find(
                "| 1 (0) | **10.00** (one seed, no interval; ± 0.50 over its 10 × 100 episodes) |"),
            std::string::npos);
}

TEST_F(ResultsTest, OnlyRunningCellIsARow) {
  auto cells = LoadCells({(runs_ / "pp_easy_mixture_s2").string()});
  ASSERT_TRUE(cells.ok()) << cells.status().ToString();
  const std::string md = ResultsMarkdown(*cells, {}, "");
  EXPECT_NE(md.find("| pp_easy | mixture | seed 2 running, iteration 35/200 | – | 11.16 |"),
            std::string::npos)
      << md;
}

TEST_F(ResultsTest, MalformedSummaryNamesFileAndField) {
  const fs::path bad = runs_ / "pp_easy_mixture_s1" / "summary.json";
  Write(bad, "{\"preset\": \"pp_easy\", \"method\": \"mixture\"");
  auto cells = LoadCells({runs_.string()});
  ASSERT_FALSE(cells.ok());
  EXPECT_EQ(cells.status().message(), bad.string() + ": not valid JSON");
  Write(bad, "{\"preset\": \"pp_easy\", \"method\": \"mixture\", \"seed\": 1, \"iterations\": 20, "
             "\"env_steps\": 1, \"wall_seconds\": 1, \"steps_to_win_mean\": \"12\"}");
  cells = LoadCells({runs_.string()});
  ASSERT_FALSE(cells.ok());
  EXPECT_EQ(cells.status().message(),
            bad.string() + ": field 'steps_to_win_mean' missing or not a finite number");
  EXPECT_EQ(cells.status().message().find('\n'), std::string::npos);
}

TEST_F(ResultsTest, MissingMetricsColumnNamesFile) {
  const fs::path csv = runs_ / "pp_easy_mixture_s0" / "metrics.csv";
  Write(csv, "iteration,env_steps\n0,0\n");
  auto cells = LoadCells({runs_.string()});
  ASSERT_FALSE(cells.ok());
  EXPECT_EQ(cells.status().message(), csv.string() + ": no column 'eval_steps_to_win'");
}

TEST_F(ResultsTest, UpdateReplacesOnlyTheBlock) {
  const fs::path doc = root_ / "docs" / "results.md";
  const std::string before = "# Results\n\nhand-written intro\n\n<!-- results:begin -->\nold\n"
                             "table\n<!-- results:end -->\n\nhand-written notes\n";
  Write(doc, before);
  ResultsOptions o;
  o.runs = {runs_.string()};
  o.update = doc.string();
  auto r = WriteResults(o);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->finished, 2);
  EXPECT_EQ(r->running, 1);
  const std::string after = Slurp(doc);
  EXPECT_EQ(after.rfind("# Results\n\nhand-written intro\n\n<!-- results:begin -->\n<!-- generated", 0), 0u)
      << after;
  EXPECT_EQ(after.find("old\ntable"), std::string::npos);
  EXPECT_NE(after.find("**11.00** ± 12.71"), std::string::npos);
  const std::string tail = "<!-- results:end -->\n\nhand-written notes\n";
  EXPECT_EQ(after.substr(after.size() - tail.size()), tail);
  // Once more: the same file (the header counts and the table are regenerated, not appended).
  ASSERT_TRUE(WriteResults(o).ok());
  EXPECT_EQ(Slurp(doc), after);

  Write(doc, "# no markers\n");
  auto missing = WriteResults(o);
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.status().message().find(doc.string() + ": no '<!-- results:begin -->' line"),
            std::string::npos);
  EXPECT_EQ(Slurp(doc), "# no markers\n");
}

TEST_F(ResultsTest, ArchiveRoundTrip) {
  ResultsOptions o;
  o.runs = {runs_.string()};
  o.archive_dir = (root_ / "cells").string();
  o.commit = "fcac2ea";
  o.out = (root_ / "from_runs.md").string();
  ASSERT_TRUE(WriteResults(o).ok());
  EXPECT_TRUE(fs::exists(root_ / "cells" / "pp_easy_mixture_s0.json"));
  EXPECT_TRUE(fs::exists(root_ / "cells" / "pp_easy_mixture_s1.json"));
  EXPECT_FALSE(fs::exists(root_ / "cells" / "pp_easy_mixture_s2.json"));  // running

  auto cells = LoadCells({(root_ / "cells").string()});
  ASSERT_TRUE(cells.ok()) << cells.status().ToString();
  ASSERT_EQ(cells->size(), 2u);
  EXPECT_EQ((*cells)[0].commit, "fcac2ea");  // summary.json had none: --commit
  EXPECT_EQ((*cells)[1].commit, "abc1234");  // recorded by the run: kept
  EXPECT_EQ((*cells)[0].curve.size(), 3u);
  EXPECT_DOUBLE_EQ((*cells)[1].curve[1].steps_to_win, 14);
  EXPECT_NE(ResultsMarkdown(*cells, {}, "").find("**11.00** ± 12.71 (seeds: 10.00 / 12.00)"),
            std::string::npos);
  // A run directory and its archive together: one cell each.
  auto both = LoadCells({runs_.string(), (root_ / "cells").string()});
  ASSERT_TRUE(both.ok()) << both.status().ToString();
  EXPECT_EQ(both->size(), 3u);

  Write(root_ / "cells" / "pp_easy_mixture_s0.json", "{\"format\": \"something else\"}");
  auto bad = LoadCells({(root_ / "cells").string()});
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find((root_ / "cells" / "pp_easy_mixture_s0.json").string() +
                                        ": field 'format'"),
            std::string::npos);
}

// Issue 31 §1: an archive keeps the run's resolved config; a run built from a modified tree is
// not archived (its commit could not rerun it).
TEST_F(ResultsTest, ArchiveKeepsTheConfigAndRefusesADirtyBuild) {
  Write(runs_ / "pp_easy_mixture_s1" / "config.pbtxt", "preset: \"pp_easy\"\nseed: 1\n");
  std::vector<std::string> written;
  auto cells = LoadCells({(runs_ / "pp_easy_mixture_s1").string()});
  ASSERT_TRUE(cells.ok());
  ASSERT_TRUE(ArchiveCells(*cells, (root_ / "cells").string(), "", &written).ok());
  auto back = LoadCells({(root_ / "cells").string()});
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  ASSERT_EQ(back->size(), 1u);
  EXPECT_EQ((*back)[0].config_text, "preset: \"pp_easy\"\nseed: 1\n");
  FinishedRun(runs_ / "pp_easy_marl_s0", 0, 15.0, "0,0,0,,20,0\n");
  Write(runs_ / "pp_easy_marl_s0" / "summary.json",
        "{\"preset\": \"pp_easy\", \"method\": \"marl\", \"seed\": 0, \"iterations\": 20, \"env_steps\": 1, "
        "\"wall_seconds\": 1, \"steps_to_win_mean\": 15, \"steps_to_win_std\": 0, \"win_rate\": 0.5, "
        "\"best_eval\": 15, \"best_iteration\": 20, \"commit\": \"abc1234-dirty\"}\n");
  auto dirty = LoadCells({(runs_ / "pp_easy_marl_s0").string()});
  ASSERT_TRUE(dirty.ok()) << dirty.status().ToString();
  const Status st = ArchiveCells(*dirty, (root_ / "cells").string(), "", &written);
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.message().find("modified tree (commit abc1234-dirty)"), std::string::npos) << st.message();
  EXPECT_FALSE(fs::exists(root_ / "cells" / "pp_easy_marl_s0.json"));
}

// Issue 31 §1: a README-configuration cell never lands in a Table 1 row.
TEST_F(ResultsTest, SetsAreNeverMixed) {
  auto runs = LoadCells({(runs_ / "pp_easy_mixture_s0").string()});
  ASSERT_TRUE(runs.ok());
  std::vector<std::string> written;
  ASSERT_TRUE(ArchiveCells(*runs, (root_ / "cells").string(), "", &written).ok());
  auto readme = LoadCells({(runs_ / "pp_easy_mixture_s1").string()}, "readme");
  ASSERT_TRUE(readme.ok());
  EXPECT_EQ((*readme)[0].set, "readme");
  ASSERT_TRUE(ArchiveCells(*readme, (root_ / "readme").string(), "", &written).ok());
  EXPECT_NE(ReadFile((root_ / "readme" / "pp_easy_mixture_s1.json").string())->find("\"set\": \"readme\""),
            std::string::npos);
  auto table = LoadCells({(root_ / "cells").string()});
  ASSERT_TRUE(table.ok());
  EXPECT_EQ((*table)[0].set, "table1");
  auto mixed = LoadCells({(root_ / "cells").string(), (root_ / "readme").string()});
  ASSERT_FALSE(mixed.ok());
  EXPECT_NE(mixed.status().message().find("cells of two sets cannot be mixed"), std::string::npos)
      << mixed.status().message();
  // An archive without the field (from before it) takes its folder's set.
  EXPECT_EQ(SetOfFolder("readme"), "readme");
  EXPECT_EQ(SetOfFolder("checks"), "check");
  EXPECT_EQ(SetOfFolder("cells"), "table1");
}

// Welch by hand: equal sizes and variances give df = 2 (n - 1); t(0.975, 2) = 4.302653.
TEST(ResultsStats, WelchIntervalByHand) {
  const WelchDifference w = WelchInterval95({1, 3}, {5, 7});
  EXPECT_DOUBLE_EQ(w.difference, 4);
  EXPECT_NEAR(w.df, 2, 1e-12);
  EXPECT_NEAR(w.half_width, 4.302652729911275 * std::sqrt(2.0), 1e-9);
  // Unequal: se^2 = 2/2 + 4/3, df = se^4 / (1^2 / 1 + (4/3)^2 / 2).
  const WelchDifference u = WelchInterval95({10, 12}, {14, 16, 18});
  EXPECT_DOUBLE_EQ(u.difference, 5);
  EXPECT_NEAR(u.df, (7.0 / 3) * (7.0 / 3) / (1 + 16.0 / 9 / 2), 1e-12);
  EXPECT_TRUE(std::isnan(WelchInterval95({1}, {2, 3}).half_width));
}

TEST_F(ResultsTest, ComparisonTableSaysWhichIsBetterAndWhatThePaperSays) {
  FinishedRun(runs_ / "pp_easy_marl_s0", 0, 30.0, "0,0,0,,20,0\n");
  FinishedRun(runs_ / "pp_easy_marl_s1", 1, 30.5, "0,0,0,,20,0\n");
  for (int s : {0, 1}) {  // FinishedRun names the method mixture: make these marl
    const fs::path f = runs_ / ("pp_easy_marl_s" + std::to_string(s)) / "summary.json";
    std::string text = *ReadFile(f.string());
    text.replace(text.find("\"mixture\""), 9, "\"marl\"");
    Write(f, text);
  }
  fs::remove_all(runs_ / "pp_easy_mixture_s2");
  auto cells = LoadCells({runs_.string()});
  ASSERT_TRUE(cells.ok()) << cells.status().ToString();
  const std::string md = ComparisonMarkdown(*cells);
  // MixTURE 10 / 12 (mean 11) against MARL 30 / 30.5 (30.25): +19.25 with a half-width of about
  // 10.8 (df 1.12), MixTURE better; the paper too (15.57 - 11.16 = 4.41).
  EXPECT_NE(md.find("| pp_easy | marl | 11.00 (2) | 30.25 (2) | 19.25 ± "), std::string::npos) << md;
  EXPECT_NE(md.find("| MixTURE better | MixTURE better (4.41) |"), std::string::npos) << md;
  const WelchDifference w = WelchInterval95({10, 12}, {30, 30.5});
  EXPECT_GT(w.half_width, 5);
  EXPECT_LT(w.half_width, w.difference);
  // Two seeds 10 / 12 against 11 / 13: the interval holds 0: not distinguishable.
  const WelchDifference close = WelchInterval95({10, 12}, {11, 13});
  EXPECT_LT(close.difference - close.half_width, 0);
  EXPECT_NE(ResultsMarkdown(*cells, {}, "").find("baseline − MixTURE"), std::string::npos);
}

TEST_F(ResultsTest, CurvesPng) {
  auto cells = LoadCells({runs_.string()});
  ASSERT_TRUE(cells.ok());
  auto script = CurvesScript(*cells, "pp_easy");
  ASSERT_TRUE(script.ok()) << script.status().ToString();
  // Iteration 10: mean env steps (600 + 700) / 2, mean 15, min 14, max 16.
  EXPECT_NE(script->find("\n650 15 14 16\n"), std::string::npos) << *script;
  EXPECT_NE(script->find("11.16 with lines dt 2"), std::string::npos);
  EXPECT_FALSE(CurvesScript(*cells, "fc_hard").ok());

  ResultsOptions o;
  o.runs = {runs_.string()};
  o.curves_dir = (root_ / "docs" / "img").string();
  o.out = (root_ / "docs" / "gen.md").string();
  auto r = WriteResults(o);
  if (!r.ok() && r.status().code() == StatusCode::kNotFound) GTEST_SKIP() << "no gnuplot";
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  const std::string png = Slurp(root_ / "docs" / "img" / "curves_pp_easy.png");
  ASSERT_GT(png.size(), 8u);
  EXPECT_EQ(png.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  EXPECT_NE(Slurp(root_ / "docs" / "gen.md").find("](img/curves_pp_easy.png)"),
            std::string::npos);
}

// The summary figure: per preset each method's mean over seeds with its interval and the paper's.
TEST_F(ResultsTest, SummaryFigureScript) {
  auto cells = LoadCells({runs_.string()});
  ASSERT_TRUE(cells.ok());
  auto script = SummaryScript(*cells);
  ASSERT_TRUE(script.ok()) << script.status().ToString();
  // MixTURE at pp_easy: seeds 10 and 12, mean 11, 95 % half-width 12.71; the paper's 11.16.
  EXPECT_NE(script->find("\n0 11 12.7062 11.16 mixture(2)\n"), std::string::npos) << *script;
  EXPECT_NE(script->find("\n1 NaN 0 11.68 ma_gail(0)\n"), std::string::npos) << *script;
  EXPECT_FALSE(SummaryScript({}).ok());
}

// `mixture results --regenerate DOCS [--check]`: every generated file from the archives, and a
// check that names each committed file that differs from what the archives generate.
TEST_F(ResultsTest, RegenerateAndCheck) {
  auto cells = LoadCells({runs_.string()});
  ASSERT_TRUE(cells.ok());
  const fs::path docs = root_ / "docs";
  for (const char* set : {"cells", "bc_dc_reference", "readme"}) {
    for (ResultCell c : *cells) {
      if (!c.finished) continue;
      c.set = std::string(set) == "cells" ? "table1" : set;
      c.commit = "abc1234";
      Write(docs / "results" / set / (c.preset + "_" + c.method + "_s" + std::to_string(c.seed) + ".json"),
            ArchiveJson(c));
    }
  }
  for (const char* md : {"results.md", "results_bc_dc.md", "results_readme.md"}) {
    Write(docs / md, std::string("# ") + md + "\n\n<!-- results:begin -->\n<!-- results:end -->\nnotes\n");
  }
  auto written = RegenerateResults(docs.string(), "gnuplot", /*check=*/false);
  if (!written.ok() && written.status().code() == StatusCode::kNotFound) GTEST_SKIP() << "no gnuplot";
  ASSERT_TRUE(written.ok()) << written.status().ToString();
  // 3 markdown files, pp_easy's curves twice (img/, img/readme/) and the summary figure.
  EXPECT_EQ(written->written.size(), 6u);
  EXPECT_NE(Slurp(docs / "results_bc_dc.md").find("**11.00** ± 12.71"), std::string::npos);
  EXPECT_EQ(Slurp(docs / "img" / "table1_summary.png").substr(0, 4), "\x89PNG");
  auto same = RegenerateResults(docs.string(), "gnuplot", /*check=*/true);
  ASSERT_TRUE(same.ok()) << same.status().ToString();
  EXPECT_EQ(same->compared.size(), 6u);
  EXPECT_TRUE(same->differing.empty()) << same->differing[0] << ": the PNGs must be reproducible";
  EXPECT_TRUE(same->written.empty());

  // A number typed into a block, a redrawn figure and a missing file are each named.
  std::string md = Slurp(docs / "results.md");
  md.replace(md.find("**11.00**"), 9, "**10.50**");
  Write(docs / "results.md", md);
  Write(docs / "img" / "curves_pp_easy.png", "not the figure");
  fs::remove(docs / "img" / "readme" / "curves_pp_easy.png");
  auto differ = RegenerateResults(docs.string(), "gnuplot", /*check=*/true);
  ASSERT_TRUE(differ.ok());
  EXPECT_EQ(differ->differing,
            (std::vector<std::string>{(docs / "img" / "curves_pp_easy.png").string(), (docs / "results.md").string(),
                                      (docs / "img" / "readme" / "curves_pp_easy.png").string()}));
  EXPECT_EQ(Slurp(docs / "img" / "curves_pp_easy.png"), "not the figure") << "--check writes nothing";

  fs::remove_all(docs / "results" / "readme");
  auto missing = RegenerateResults(docs.string(), "gnuplot", true);
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.status().message().find("results/readme: no such archive folder"), std::string::npos)
      << missing.status().message();
}

// The BC+DC reference page's comparison: per preset the reference BC+DC, the paper's, the fixed
// BC+DC and MixTURE, whether the paper's value is inside each interval, and the Welch difference.
TEST_F(ResultsTest, ReferenceComparisonPutsBothBcDcBesideThePaper) {
  auto make = [](const std::string& method, const std::string& set, std::vector<double> values) {
    std::vector<ResultCell> out;
    for (size_t k = 0; k < values.size(); ++k) {
      ResultCell c;
      c.preset = "pp_easy", c.method = method, c.seed = static_cast<int64_t>(k), c.finished = true;
      c.steps_to_win_mean = values[k], c.set = set;
      out.push_back(c);
    }
    return out;
  };
  const auto reference = make("bc_dc", "bc_dc_reference", {11.5, 12.0, 12.5});  // 12 ± 1.24
  auto table1 = make("bc_dc", "table1", {9.0, 9.5, 10.0});                       // 9.5: outside 11.84
  for (const ResultCell& c : make("mixture", "table1", {10.0, 11.0, 12.0})) table1.push_back(c);
  const std::string md = ReferenceComparisonMarkdown(reference, table1);
  EXPECT_NE(md.find("| pp_easy | 11.84 | 12.00 ± 1.24 (3) | inside | 9.50 ± 1.24 (3) | outside | 11.00 ± 2.48 (3) | 1.00 ± "),
            std::string::npos) << md;
  EXPECT_EQ(ReferenceComparisonMarkdown({}, table1), "");
}

}  // namespace
}  // namespace mixture::study
