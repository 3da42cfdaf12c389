// report.md of `mixture study report` (study/report.h): the summary tables, the tests, the
// figures' links and the training sets.
#include <cmath>
#include <map>
#include <iterator>
#include <set>
#include <string>
#include <vector>

#include "common/text_proto.h"
#include "study.pb.h"
#include "study/report_data.h"

namespace mixture::study::report {
namespace {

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

// Text from a participant, safe inside a markdown table or list: no markup, no HTML, one line.
std::string EscapeMarkdown(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '\n' || c == '\r' || c == '\t') {
      out += ' ';
    } else if (c == '<') {
      out += "&lt;";
    } else if (c == '>') {
      out += "&gt;";
    } else if (c == '&') {
      out += "&amp;";
    } else if (std::string("\\`*_[]()|~").find(c) != std::string::npos) {
      out += '\\', out += c;
    } else {
      out += c;
    }
  }
  return out;
}

// The demographic fields with choices in STUDY/protocol.pbtxt (empty when it cannot be read:
// every field then counts as free text).
std::set<std::string> ChoiceFields(const std::string& study_dir) {
  std::set<std::string> out;
  proto::StudyProtocol protocol;  // study serve's copy; only its demographic fields are read
  if (!LoadTextProto(study_dir + "/protocol.pbtxt", &protocol).ok()) return out;
  for (const auto& f : protocol.demographics()) {
    if (f.choices_size() > 0) out.insert(f.name());
  }
  return out;
}

std::string Demographics(const ReportOptions& o, const std::vector<Participant>& ps) {
  const std::set<std::string> choices = ChoiceFields(o.study_dir);
  std::map<std::string, std::map<std::string, int>> counts;
  for (const Participant& p : ps) {
    bool played = false;  // those who never played are in no count
    for (const StudyRound& r : p.rounds) played = played || !r.practice;
    if (!played) continue;
    for (const auto& [field, value] : p.demographics) ++counts[field][value];
  }
  std::string md, hidden;
  for (const auto& [field, values] : counts) {
    if (!o.free_text && !choices.count(field)) {
      hidden += (hidden.empty() ? "" : ", ") + EscapeMarkdown(field);
      continue;
    }
    md += "- " + EscapeMarkdown(field) + ":";
    for (const auto& [value, n] : values) md += " " + EscapeMarkdown(value) + " (" + std::to_string(n) + ")";
    md += "\n";
  }
  if (!hidden.empty()) {
    md += "- free-text answers (" + hidden + "): in each participant.json, not listed here (`--free-text` lists them)\n";
  }
  return md;
}

// Participants who played no non-practice round: in no table or test, named here.
std::vector<std::string> NeverPlayed(const std::vector<Participant>& ps) {
  std::vector<std::string> out;
  for (const Participant& p : ps) {
    bool played = false;
    for (const StudyRound& r : p.rounds) played = played || !r.practice;
    if (!played) out.push_back(p.id);
  }
  return out;
}

}  // namespace

std::string ReportMarkdown(const ReportOptions& o, const StudyData& d,
                           const std::vector<TestRow>& tests,
                           const std::vector<TrainingSet>& sets) {
  int done = 0;
  for (const Participant& p : d.participants) done += p.done;
  const std::vector<std::string> idle = NeverPlayed(d.participants);
  std::string md = "# User study report\n\n";
  md += "Study: `" + o.study_dir + "`. Participants: " + std::to_string(d.participants.size() - idle.size()) +
        " who played (" + std::to_string(done) + " done). Levels: ";
  for (size_t i = 0; i < d.levels.size(); ++i) md += (i ? ", " : "") + d.levels[i];
  md += ".\n";
  if (!idle.empty()) {
    md += "\nJoined but never played a round (in no count, table or test): ";
    for (size_t i = 0; i < idle.size(); ++i) md += (i ? ", " : "") + EscapeMarkdown(idle[i]);
    md += ".\n";
  }
  md += "\n" + Demographics(o, d.participants);
  md += "\n## H1: workload (raw NASA-TLX) and usability (SUS), mean ± sd\n\n";
  md += "| condition | participants | TLX | SUS |\n|---|---|---|---|\n";
  for (const char* condition : kConditions) {
    const auto& by_id = Find(d.questionnaires, condition);
    md += std::string("| ") + condition + " | " + std::to_string(by_id.size()) + " | " +
          MeanSd(Column(by_id, TlxOf)) + " | " + MeanSd(Column(by_id, SusOf)) + " |\n";
  }
  md += "\n## H2: performance by level, mean ± sd over participants\n\n";
  md += "| condition | level | participants";
  for (const Measure& m : kMeasures) md += std::string(" | ") + m.label;
  md += " | win rate |\n|---|---|---";
  for (size_t k = 0; k < std::size(kMeasures); ++k) md += "|---";
  md += "|---|\n";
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


}  // namespace mixture::study::report
