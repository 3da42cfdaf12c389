// metrics.csv of a run directory: one row per iteration of the learner's IterationMetrics,
// written by the in-process loop (run/trainer.h) and by the learner role (learner_service.h).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "common/status.h"
#include "learner/learner.h"

namespace mixture::learner {

// metrics.csv: the header and one iteration's row (eval columns empty unless `eval`).
const char* MetricsCsvHeader();
// The whole file: the header, then `rows`, one per line.
std::string MetricsCsvText(const std::vector<std::string>& rows);
std::string MetricsCsvRow(int64_t iteration, int64_t env_steps, double wall,
                          const IterationMetrics& m, bool eval, double score, double win);
// The rows of an existing metrics.csv up to `iteration` (for --resume; none when the file is
// missing). A row whose first column is not an iteration number is an error naming the file and
// line, not a silent loss.
StatusOr<std::vector<std::string>> MetricsCsvRowsUpTo(const std::string& path, int64_t iteration);

// The last row's iteration, env steps and wall seconds (the learner's own account of a run:
// `mixture train` writes summary.json from it). A missing file, no row or a malformed last row is
// an error naming the file.
struct MetricsCsvTotals {
  int64_t iteration = 0, env_steps = 0;
  double wall_seconds = 0;
};
StatusOr<MetricsCsvTotals> LastMetricsCsvRow(const std::string& path);

}  // namespace mixture::learner
