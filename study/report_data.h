// The user study report's data and helpers shared by study/report.cc (tables, tests, figures)
// and study/report_markdown.cc (report.md). Private to those files.
#pragma once

#include <cmath>
#include <functional>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include "study/participant.h"
#include "study/report.h"
#include "study/stats.h"
#include "study/training_sets.h"

namespace mixture::study::report {

inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
inline const char* const kConditions[2] = {kNoComm, kWithComm};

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
inline const Measure kMeasures[5] = {{"score", "Score", &CellValue::score},
                              {"tasks", "Tasks completed (fires extinguished)", &CellValue::tasks},
                              {"decision_seconds", "Decision time per step (s)", &CellValue::decision_seconds},
                              {"unchosen_share", "Robots without a choice (share of robot-steps)",
                               &CellValue::unchosen_share},
                              {"seconds_per_step", "Time per step (s)", &CellValue::seconds_per_step}};

// A number in a table: "NA" for NaN, else up to 10 significant digits.
std::string Fmt(double v, const char* format = "%.10g");
// SUS of a questionnaire, NaN while its form is not answered; the raw TLX.
double SusOf(const Questionnaire& q);
double TlxOf(const Questionnaire& q);
// The values of `get` / `field` over participants, leaving out unanswered ones (NaN).
std::vector<double> Column(const std::map<std::string, Questionnaire>& by_id,
                           const std::function<double(const Questionnaire&)>& get);
std::vector<double> Column(const std::map<std::string, CellValue>& by_id, CellField field);
std::string MeanSd(const std::vector<double>& v);

template <typename Map>
const typename Map::mapped_type& Find(const Map& m, const typename Map::key_type& key) {
  static const typename Map::mapped_type empty{};
  auto it = m.find(key);
  return it == m.end() ? empty : it->second;
}

// report.md: the summary tables, the tests, the figures' links and the training sets.
std::string ReportMarkdown(const ReportOptions& o, const StudyData& d, const std::vector<TestRow>& tests,
                           const std::vector<TrainingSet>& sets);

}  // namespace mixture::study::report
