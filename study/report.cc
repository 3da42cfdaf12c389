#include "study/report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <limits>
#include <map>
#include <set>

#include <nlohmann/json.hpp>

#include "common/file_util.h"
#include "envs/demos/demo_io.h"
#include "study/participant.h"
#include "study/plot.h"
#include "study/stats.h"
#include "study/training_sets.h"

namespace mixture::study {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
const char* const kConditions[2] = {kNoComm, kWithComm};

// One participant's values in one condition x level: means over their non-practice rounds.
struct CellValue {
  int rounds = 0;
  int won = 0;
  double score = 0;
  double tasks = 0;             // fires extinguished
  double seconds_per_step = 0;
  double decision_seconds = 0, unchosen_share = 0;  // NaN when no round of the cell has them
  int decision_rounds = 0, unchosen_rounds = 0;
};

// Everything the tables and tests are computed from.
struct StudyData {
  std::vector<Participant> participants;
  std::vector<std::string> levels;  // easy, medium, hard first, then other names sorted
  // [condition][id]
  std::map<std::string, std::map<std::string, Questionnaire>> questionnaires;
  // [condition][level][id]
  std::map<std::string, std::map<std::string, std::map<std::string, CellValue>>> cells;
};

using CellField = double CellValue::*;
struct Measure {
  const char* name;   // in CSV / report
  const char* label;  // axis label
  CellField field;
};
// Decision time and the share of robots left without a choice are what the paper's workload
// argument needs in tick mode, where a step's wall time is the tick (issue 32 §1).
const Measure kMeasures[5] = {{"score", "Score", &CellValue::score},
                              {"tasks", "Tasks completed (fires extinguished)", &CellValue::tasks},
                              {"decision_seconds", "Decision time per step (s)", &CellValue::decision_seconds},
                              {"unchosen_share", "Robots without a choice (share of robot-steps)",
                               &CellValue::unchosen_share},
                              {"seconds_per_step", "Time per step (s)", &CellValue::seconds_per_step}};

// A number in a table: "NA" for NaN, else up to 10 significant digits.
std::string Fmt(double v, const char* format = "%.10g") {
  if (!std::isfinite(v)) return "NA";
  char buf[48];
  std::snprintf(buf, sizeof(buf), format, v);
  return buf;
}

std::string CsvField(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) out += c == '"' ? std::string("\"\"") : std::string(1, c);
  return out + "\"";
}

std::string CsvRow(const std::vector<std::string>& fields) {
  std::string row;
  for (size_t i = 0; i < fields.size(); ++i) row += (i ? "," : "") + CsvField(fields[i]);
  return row + "\n";
}

int LevelRank(const std::string& level) {
  static const char* const known[3] = {"easy", "medium", "hard"};
  for (int k = 0; k < 3; ++k) {
    if (level == known[k]) return k;
  }
  return 3;
}

StudyData Aggregate(std::vector<Participant> participants) {
  StudyData d;
  std::set<std::string> levels;
  for (const Participant& p : participants) {
    for (const auto& [condition, q] : p.questionnaires) d.questionnaires[condition][p.id] = q;
    for (const StudyRound& r : p.rounds) {
      if (r.practice) continue;
      levels.insert(r.level);
      CellValue& c = d.cells[r.condition][r.level][p.id];
      ++c.rounds;
      c.won += r.won;
      c.score += r.score;
      c.tasks += r.fires_extinguished;
      c.seconds_per_step += r.seconds_per_step;
      if (std::isfinite(r.decision_seconds)) c.decision_seconds += r.decision_seconds, ++c.decision_rounds;
      if (std::isfinite(r.unchosen_share)) c.unchosen_share += r.unchosen_share, ++c.unchosen_rounds;
    }
  }
  for (auto& [condition, by_level] : d.cells) {
    for (auto& [level, by_id] : by_level) {
      for (auto& [id, c] : by_id) {
        c.score /= c.rounds;
        c.tasks /= c.rounds;
        c.seconds_per_step /= c.rounds;
        c.decision_seconds = c.decision_rounds ? c.decision_seconds / c.decision_rounds : kNaN;
        c.unchosen_share = c.unchosen_rounds ? c.unchosen_share / c.unchosen_rounds : kNaN;
      }
    }
  }
  d.levels.assign(levels.begin(), levels.end());
  std::stable_sort(d.levels.begin(), d.levels.end(), [](const auto& a, const auto& b) {
    return LevelRank(a) < LevelRank(b);
  });
  d.participants = std::move(participants);
  return d;
}

// ---- Summary tables -------------------------------------------------------------------------

// SUS of a questionnaire, NaN while its form is not answered.
double SusOf(const Questionnaire& q) { return q.has_sus ? q.sus_score : kNaN; }
double TlxOf(const Questionnaire& q) { return q.tlx_score; }

// The values of `get` over participants, leaving out unanswered ones (NaN).
std::vector<double> Column(const std::map<std::string, Questionnaire>& by_id,
                           const std::function<double(const Questionnaire&)>& get) {
  std::vector<double> out;
  for (const auto& [id, q] : by_id) {
    if (std::isfinite(get(q))) out.push_back(get(q));
  }
  return out;
}

std::vector<double> Column(const std::map<std::string, CellValue>& by_id, CellField field) {
  std::vector<double> out;
  for (const auto& [id, c] : by_id) {
    if (std::isfinite(c.*field)) out.push_back(c.*field);  // NaN: the cell's rounds lack it
  }
  return out;
}

template <typename Map>
const typename Map::mapped_type& Find(const Map& m, const typename Map::key_type& key) {
  static const typename Map::mapped_type empty{};
  auto it = m.find(key);
  return it == m.end() ? empty : it->second;
}

std::string QuestionnairesCsv(const StudyData& d) {
  std::vector<std::string> header = {"condition", "participants", "tlx_mean", "tlx_std"};
  for (const char* s : kTlxSubscaleNames) {
    header.push_back(std::string(s) + "_mean");
    header.push_back(std::string(s) + "_std");
  }
  header.insert(header.end(), {"sus_participants", "sus_mean", "sus_std"});
  std::string csv = CsvRow(header);
  for (const char* condition : kConditions) {
    const auto& by_id = Find(d.questionnaires, condition);
    std::vector<std::string> row = {condition, std::to_string(by_id.size())};
    auto add = [&](const std::function<double(const Questionnaire&)>& get) {
      const std::vector<double> v = Column(by_id, get);
      row.push_back(Fmt(Mean(v)));
      row.push_back(Fmt(SampleStd(v)));
    };
    add(TlxOf);
    for (int i = 0; i < kTlxSubscales; ++i) add([i](const Questionnaire& q) { return q.tlx[i]; });
    row.push_back(std::to_string(Column(by_id, SusOf).size()));
    add(SusOf);
    csv += CsvRow(row);
  }
  return csv;
}

std::string PerformanceCsv(const StudyData& d) {
  std::vector<std::string> header = {"condition", "level", "participants", "rounds"};
  for (const Measure& m : kMeasures) {
    header.push_back(std::string(m.name) + "_mean");
    header.push_back(std::string(m.name) + "_std");
  }
  header.push_back("win_rate");
  std::string csv = CsvRow(header);
  for (const char* condition : kConditions) {
    for (const std::string& level : d.levels) {
      const auto& by_id = Find(Find(d.cells, condition), level);
      int rounds = 0, won = 0;
      for (const auto& [id, c] : by_id) rounds += c.rounds, won += c.won;
      std::vector<std::string> row = {condition, level, std::to_string(by_id.size()),
                                      std::to_string(rounds)};
      for (const Measure& m : kMeasures) {
        const std::vector<double> v = Column(by_id, m.field);
        row.push_back(Fmt(Mean(v)));
        row.push_back(Fmt(SampleStd(v)));
      }
      row.push_back(Fmt(rounds ? static_cast<double>(won) / rounds : kNaN));
      csv += CsvRow(row);
    }
  }
  return csv;
}

std::string ParticipantCsvs(const StudyData& d, std::string* cells) {
  std::vector<std::string> header = {"participant", "done", "condition", "tlx", "sus"};
  for (const char* s : kTlxSubscaleNames) header.push_back(s);
  std::string csv = CsvRow(header);
  std::vector<std::string> cell_header = {"participant", "condition", "level", "rounds", "won"};
  for (const Measure& m : kMeasures) cell_header.push_back(m.name);
  *cells = CsvRow(cell_header);
  for (const Participant& p : d.participants) {
    for (const char* condition : kConditions) {
      auto q = p.questionnaires.find(condition);
      if (q != p.questionnaires.end()) {
        std::vector<std::string> row = {p.id, p.done ? "true" : "false", condition,
                                        Fmt(q->second.tlx_score), Fmt(SusOf(q->second))};
        for (double v : q->second.tlx) row.push_back(Fmt(v));
        csv += CsvRow(row);
      }
      for (const std::string& level : d.levels) {
        const auto& by_id = Find(Find(d.cells, condition), level);
        auto c = by_id.find(p.id);
        if (c == by_id.end()) continue;
        std::vector<std::string> row = {p.id, condition, level, std::to_string(c->second.rounds),
                                        std::to_string(c->second.won)};
        for (const Measure& m : kMeasures) row.push_back(Fmt(c->second.*m.field));
        *cells += CsvRow(row);
      }
    }
  }
  return csv;
}

// ---- Tests ----------------------------------------------------------------------------------

std::vector<TestRow> RunTests(const StudyData& d) {
  std::vector<TestRow> rows;
  const auto& qn = Find(d.questionnaires, kNoComm);
  const auto& qw = Find(d.questionnaires, kWithComm);
  for (const char* measure : {"tlx", "sus"}) {
    PairedValues pairs;
    for (const auto& [id, q] : qn) {
      auto other = qw.find(id);
      if (other == qw.end()) continue;
      const auto get = measure[0] == 't' ? TlxOf : SusOf;
      if (!std::isfinite(get(q)) || !std::isfinite(get(other->second))) continue;
      pairs.nocomm.push_back(get(q));
      pairs.withcomm.push_back(get(other->second));
    }
    QuestionnaireTests(measure, pairs, &rows);
  }
  for (const Measure& m : kMeasures) {
    PairedValues all;
    for (const std::string& level : d.levels) {
      PairedValues pairs;
      const auto& cn = Find(Find(d.cells, kNoComm), level);
      const auto& cw = Find(Find(d.cells, kWithComm), level);
      for (const auto& [id, c] : cn) {
        auto other = cw.find(id);
        if (other == cw.end() || !std::isfinite(c.*m.field) || !std::isfinite(other->second.*m.field)) continue;
        pairs.nocomm.push_back(c.*m.field);
        pairs.withcomm.push_back(other->second.*m.field);
      }
      rows.push_back(PerformanceTestRow(m.name, level, pairs));
      all.nocomm.insert(all.nocomm.end(), pairs.nocomm.begin(), pairs.nocomm.end());
      all.withcomm.insert(all.withcomm.end(), pairs.withcomm.begin(), pairs.withcomm.end());
    }
    rows.push_back(PerformanceTestRow(m.name, "all", all));
  }
  return rows;
}

std::string TestsCsv(const std::vector<TestRow>& rows) {
  std::string csv = CsvRow({"measure", "level", "test", "n", "statistic", "value", "df1", "df2",
                            "p", "effect", "effect_value", "nocomm_mean", "withcomm_mean",
                            "change_percent", "note"});
  for (const TestRow& r : rows) {
    csv += CsvRow({r.measure, r.level, r.test, std::to_string(r.n), r.statistic_name,
                   Fmt(r.statistic), Fmt(r.df1), Fmt(r.df2), Fmt(r.p), r.effect_name,
                   Fmt(r.effect), Fmt(r.nocomm_mean), Fmt(r.withcomm_mean),
                   Fmt(r.change_percent), r.note});
  }
  return csv;
}

// ---- report.md and figures ------------------------------------------------------------------

std::string MeanSd(const std::vector<double>& v) {
  return Fmt(Mean(v), "%.2f") + " ± " + Fmt(SampleStd(v), "%.2f");
}

std::string PValue(double p) {
  if (!std::isfinite(p)) return "NA";
  return p < 0.001 ? "< 0.001" : Fmt(p, "%.3f");
}

std::string TestsMarkdown(const std::vector<TestRow>& rows) {
  std::string md =
      "| measure | level | test | n | statistic | df | p | effect size | noComm | withComm | "
      "change |\n|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const TestRow& r : rows) {
    std::string df = Fmt(r.df1);
    if (std::isfinite(r.df2)) df += ", " + Fmt(r.df2);
    const bool comparison = r.test == "paired_t" || r.test == "wilcoxon_signed_rank";
    md += "| " + r.measure + " | " + r.level + " | " + r.test + " | " + std::to_string(r.n) +
          " | " +
          (r.note.empty() || std::isfinite(r.statistic)
               ? r.statistic_name + " = " + Fmt(r.statistic, "%.4g")
               : "not run: " + r.note) +
          " | " + (std::isfinite(r.df1) ? df : "") + " | " + PValue(r.p) + " | " +
          (r.effect_name.empty() ? "" : r.effect_name + " = " + Fmt(r.effect, "%.3f")) + " | " +
          (comparison ? Fmt(r.nocomm_mean, "%.2f") + " | " + Fmt(r.withcomm_mean, "%.2f") +
                            " | " + Fmt(r.change_percent, "%+.1f") + " %"
                      : " | | ") +
          " |\n";
  }
  return md;
}

std::string Demographics(const std::vector<Participant>& ps) {
  std::map<std::string, std::map<std::string, int>> counts;
  for (const Participant& p : ps) {
    for (const auto& [field, value] : p.demographics) ++counts[field][value];
  }
  std::string md;
  for (const auto& [field, values] : counts) {
    md += "- " + field + ":";
    for (const auto& [value, n] : values) md += " " + value + " (" + std::to_string(n) + ")";
    md += "\n";
  }
  return md;
}

std::string ReportMarkdown(const ReportOptions& o, const StudyData& d,
                           const std::vector<TestRow>& tests,
                           const std::vector<TrainingSet>& sets) {
  int done = 0;
  for (const Participant& p : d.participants) done += p.done;
  std::string md = "# User study report\n\n";
  md += "Study: `" + o.study_dir + "`. Participants: " + std::to_string(d.participants.size()) +
        " (" + std::to_string(done) + " done). Levels: ";
  for (size_t i = 0; i < d.levels.size(); ++i) md += (i ? ", " : "") + d.levels[i];
  md += ".\n\n" + Demographics(d.participants);
  md += "\n## H1: workload (raw NASA-TLX) and usability (SUS), mean ± sd\n\n";
  md += "| condition | participants | TLX | SUS |\n|---|---|---|---|\n";
  for (const char* condition : kConditions) {
    const auto& by_id = Find(d.questionnaires, condition);
    md += std::string("| ") + condition + " | " + std::to_string(by_id.size()) + " | " +
          MeanSd(Column(by_id, TlxOf)) + " | " + MeanSd(Column(by_id, SusOf)) + " |\n";
  }
  md += "\n## H2: performance by level, mean ± sd over participants\n\n";
  md += "| condition | level | participants | score | tasks completed | time per step (s) | "
        "win rate |\n|---|---|---|---|---|---|---|\n";
  for (const char* condition : kConditions) {
    for (const std::string& level : d.levels) {
      const auto& by_id = Find(Find(d.cells, condition), level);
      int rounds = 0, won = 0;
      for (const auto& [id, c] : by_id) rounds += c.rounds, won += c.won;
      md += std::string("| ") + condition + " | " + level + " | " +
            std::to_string(by_id.size());
      for (const Measure& m : kMeasures) md += " | " + MeanSd(Column(by_id, m.field));
      md += " | " + Fmt(rounds ? 100.0 * won / rounds : kNaN, "%.0f") + " % |\n";
    }
  }
  md += "\n## Tests (differences noComm - withComm; change = (noComm - withComm) / withComm)"
        "\n\n" + TestsMarkdown(tests);
  if (o.plots) {
    md += "\n![Fig. 4: TLX and SUS](fig4_workload_sus.png)\n\n"
          "![Fig. 5: performance](fig5_performance.png)\n";
  }
  md += "\n## Training sets (non-practice rounds";
  md += o.wins_only ? ", won rounds only" : "";
  md += o.min_rating ? ", participants rated >= " + Fmt(*o.min_rating) : "";
  md += ")\n\n| file | participants | rounds | episodes | steps |\n|---|---|---|---|---|\n";
  for (const TrainingSet& s : sets) {
    int64_t steps = 0;
    for (const auto& e : s.episodes) steps += e.length();
    md += "| " + (s.files ? s.path : s.path + " (none, not written)") + " | " +
          std::to_string(s.participants.size()) + " | " + std::to_string(s.files) + " | " +
          std::to_string(s.episodes.size()) + " | " + std::to_string(steps) + " |\n";
  }
  return md;
}

std::vector<BarPanel> Fig4Panels(const StudyData& d) {
  std::vector<BarPanel> panels;
  for (bool tlx : {true, false}) {
    BarPanel panel;
    panel.title = tlx ? "Workload (raw NASA-TLX)" : "System usability (SUS)";
    panel.ylabel = tlx ? "TLX (0-100, lower is better)" : "SUS (0-100, higher is better)";
    panel.categories = {"all levels"};
    for (const char* condition : kConditions) {
      const std::vector<double> v = Column(Find(d.questionnaires, condition), tlx ? TlxOf : SusOf);
      panel.series.push_back({condition, {Mean(v)}, {SampleStd(v)}});
    }
    panels.push_back(std::move(panel));
  }
  return panels;
}

std::vector<BarPanel> Fig5Panels(const StudyData& d) {
  std::vector<BarPanel> panels;
  for (const Measure& m : kMeasures) {
    BarPanel panel;
    panel.title = m.label;
    panel.ylabel = m.label;
    panel.categories = d.levels;
    for (const char* condition : kConditions) {
      BarSeries series{condition, {}, {}};
      for (const std::string& level : d.levels) {
        const std::vector<double> v = Column(Find(Find(d.cells, condition), level), m.field);
        series.mean.push_back(Mean(v));
        series.err.push_back(SampleStd(v));
      }
      panel.series.push_back(std::move(series));
    }
    bool any = false;  // rounds recorded before the choice times have no decision measures
    for (const BarSeries& series : panel.series) {
      for (double v : series.mean) any = any || std::isfinite(v);
    }
    if (any) panels.push_back(std::move(panel));
  }
  return panels;
}

Status Write(const ReportOptions& o, const std::string& name, const std::string& data,
             ReportSummary* summary) {
  RETURN_IF_ERROR(WriteFileAtomically((std::filesystem::path(o.out_dir) / name).string(), data));
  summary->files.push_back(name);
  return Status::Ok();
}

Status CheckOptions(const ReportOptions& o) {
  if (o.study_dir.empty()) return InvalidArgumentError("no study directory given");
  if (o.out_dir.empty()) return InvalidArgumentError("no output directory given (--out)");
  if (o.min_rating.has_value() != !o.ratings_file.empty()) {
    return InvalidArgumentError("--min-rating and --ratings go together");
  }
  if (o.min_rating && !std::isfinite(*o.min_rating)) {
    return InvalidArgumentError("--min-rating must be a finite number");
  }
  return Status::Ok();
}

}  // namespace

StatusOr<ReportSummary> WriteStudyReport(const ReportOptions& o) {
  RETURN_IF_ERROR(CheckOptions(o));
  ASSIGN_OR_RETURN(std::vector<Participant> participants, LoadParticipants(o.study_dir));
  if (participants.empty()) {
    return FailedPreconditionError(o.study_dir + "/participants: no participants yet");
  }
  const StudyData d = Aggregate(std::move(participants));
  // Everything is read and checked before the first file is written.
  ASSIGN_OR_RETURN(std::vector<TrainingSet> sets, BuildTrainingSets(o, d.participants, d.levels));
  std::vector<BarPanel> fig4 = Fig4Panels(d), fig5 = Fig5Panels(d);
  std::string png4, png5;
  if (o.plots) {
    ASSIGN_OR_RETURN(png4, RenderBarChart(o.gnuplot, fig4, 900, 450));
    ASSIGN_OR_RETURN(png5, RenderBarChart(o.gnuplot, fig5, 500 * static_cast<int>(std::max<size_t>(fig5.size(), 1)), 450));
  }
  const std::vector<TestRow> tests = RunTests(d);
  RETURN_IF_ERROR(MakeDirs((std::filesystem::path(o.out_dir) / "demos").string()));
  ReportSummary summary;
  summary.participants = static_cast<int>(d.participants.size());
  std::string cells_csv;
  const std::string participants_csv = ParticipantCsvs(d, &cells_csv);
  RETURN_IF_ERROR(Write(o, "questionnaires.csv", QuestionnairesCsv(d), &summary));
  RETURN_IF_ERROR(Write(o, "performance.csv", PerformanceCsv(d), &summary));
  RETURN_IF_ERROR(Write(o, "tests.csv", TestsCsv(tests), &summary));
  RETURN_IF_ERROR(Write(o, "participant_questionnaires.csv", participants_csv, &summary));
  RETURN_IF_ERROR(Write(o, "participant_cells.csv", cells_csv, &summary));
  if (o.plots) {
    RETURN_IF_ERROR(Write(o, "fig4_workload_sus.png", png4, &summary));
    RETURN_IF_ERROR(Write(o, "fig5_performance.png", png5, &summary));
  }
  for (const TrainingSet& s : sets) {
    if (s.files == 0) {  // no rounds kept: no file, and none left over from an earlier run
      std::error_code ec;
      std::filesystem::remove(std::filesystem::path(o.out_dir) / s.path, ec);
      continue;
    }
    RETURN_IF_ERROR(envs::WriteDemoFile((std::filesystem::path(o.out_dir) / s.path).string(),
                                        s.header, s.episodes));
    summary.files.push_back(s.path);
    summary.training_episodes += static_cast<int64_t>(s.episodes.size());
  }
  RETURN_IF_ERROR(Write(o, "report.md", ReportMarkdown(o, d, tests, sets), &summary));
  return summary;
}

}  // namespace mixture::study
