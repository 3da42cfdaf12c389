// `mixture study report`: a study directory (docs/user-study.md) into the paper's §5.2 tables,
// tests and figures, and into training sets.
//
// OUT/
//   report.md                       summary tables, the tests and the relative changes
//   questionnaires.csv              per condition: participants, raw TLX (and subscales), SUS
//   performance.csv                 per condition x level: participants, rounds, score, tasks
//                                   completed (fires extinguished), time per step, win rate
//   tests.csv                       the tests, one row each (measure, level, test, n, statistic,
//                                   df, p, effect size, condition means, relative change)
//   participant_questionnaires.csv  per participant x condition; participant_cells.csv per
//                                   participant x condition x level (the paired values)
//   fig4_workload_sus.png           TLX and SUS by condition (mean, +-1 sd), as the paper's Fig. 4
//   fig5_performance.png            score, tasks, time per step by level and condition (Fig. 5)
//   demos/<level>_nocomm.demo, demos/<level>_withcomm.demo   training sets
//
// A participant's value in a cell is the mean over their non-practice rounds there; cell
// statistics are over participants. Paired tests (noComm vs withComm, differences noComm -
// withComm) use the participants who have both values: TLX and SUS get Shapiro-Wilk on the
// differences, Levene (mean- and median-centred) between conditions and a paired t-test (the
// paper's H1); score, tasks and time per step get the paired Wilcoxon signed-rank test per
// level and over all levels (pairs participant x level; H2). Relative change = (noComm -
// withComm) / withComm, the paper's "workload reduced by 44.3 %". A test that cannot run
// (too few pairs, no variation) is a row with its reason instead of numbers.
//
// Training sets merge the non-practice rounds' demo files over participants per level and
// condition (--wins-only: won rounds; --min-rating: participants rated >= R); the statistics
// always use every participant and round. Every file is written atomically.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "common/status.h"

namespace mixture::study {

struct ReportOptions {
  std::string study_dir;
  std::string out_dir;
  bool wins_only = false;
  std::optional<double> min_rating;  // with ratings_file
  std::string ratings_file;          // JSON {"<id>": rating}
  bool plots = true;
  std::string gnuplot = "gnuplot";   // program name or path (execvp, no shell)
  // report.md lists the answers of free-text demographic fields (those without choices in
  // STUDY/protocol.pbtxt; every field when it is missing) only when this is set; they are in
  // participant.json either way. Listed answers are escaped.
  bool free_text = false;
};

struct ReportSummary {
  int participants = 0;
  std::vector<std::string> files;  // written, relative to out_dir
  int64_t training_episodes = 0;
};

StatusOr<ReportSummary> WriteStudyReport(const ReportOptions& options);

}  // namespace mixture::study
