// `mixture study compare`: the paper's Fig. 3 for a study's training runs — steps-to-win of every
// method (MixTURE on noComm data, MA-GAIL on withComm data, ...) per level, from each run's
// summary.json (the final §8.4 protocol); several runs of one level and method (seeds) give a
// mean and a standard deviation over runs.
#pragma once

#include <string>
#include <vector>

#include "common/status.h"

namespace mixture::study {

struct CompareRun {
  std::string level;  // the study level the run trained on
  std::string dir;    // run directory holding summary.json
};

// Parses "LEVEL=RUN_DIR" (LEVEL as the study's level names).
StatusOr<CompareRun> ParseCompareRun(const std::string& arg);

// Writes DIR/compare.md, DIR/compare.csv and (unless gnuplot is empty) DIR/compare.png.
Status WriteComparison(const std::vector<CompareRun>& runs, const std::string& out_dir,
                       const std::string& gnuplot = "gnuplot");

}  // namespace mixture::study
