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
#include "study/report_data.h"
#include "study/training_sets.h"

namespace mixture::study {
namespace report {

// A number in a table: "NA" for NaN, else up to 10 significant digits.
std::string Fmt(double v, const char* format) {
  if (!std::isfinite(v)) return "NA";
  char buf[48];
  std::snprintf(buf, sizeof(buf), format, v);
  return buf;
}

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

std::string MeanSd(const std::vector<double>& v) {
  return Fmt(Mean(v), "%.2f") + " ± " + Fmt(SampleStd(v), "%.2f");
}

}  // namespace report

namespace {

using namespace report;  // NOLINT: the report's own helpers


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

std::vector<BarPanel> Fig4Panels(const StudyData& d) {
  std::vector<BarPanel> panels;
  for (bool tlx : {true, false}) {
    BarPanel panel;
    panel.title = tlx ? "Workload (raw NASA-TLX)" : "System usability (SUS)";
    panel.ylabel = tlx ? "TLX (0-100, lower is better)" : "SUS (0-100, higher is better)";
    panel.categories = {"all levels"};
    panel.ymin = 0, panel.ymax = 100;  // both scales are 0-100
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
    if (std::string(m.name) != "score") panel.ymin = 0;  // counts, seconds, shares (a score can be < 0)
    if (std::string(m.name) == "unchosen_share") panel.ymax = 1;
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
