#include "study/compare.h"

#include <cmath>
#include <algorithm>
#include <map>

#include <nlohmann/json.hpp>

#include "common/file_util.h"
#include "study/participant.h"
#include "study/plot.h"
#include "study/stats.h"

namespace mixture::study {
namespace {

struct Cell {
  std::vector<double> steps;  // one final steps-to-win per run
  std::vector<std::string> dirs;
};

StatusOr<std::pair<std::string, double>> ReadSummary(const std::string& dir) {
  const std::string file = dir + "/summary.json";
  ASSIGN_OR_RETURN(std::string text, ReadFile(file));
  const nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  if (!j.is_object()) return DataLossError(file + ": not a JSON object");
  if (!j.contains("method") || !j["method"].is_string()) return DataLossError(file + ": method: missing");
  if (!j.contains("steps_to_win_mean") || !j["steps_to_win_mean"].is_number()) {
    return DataLossError(file + ": steps_to_win_mean: missing");
  }
  const double v = j["steps_to_win_mean"].get<double>();
  if (!std::isfinite(v) || v < 0) return DataLossError(file + ": steps_to_win_mean: not a count");
  return std::make_pair(j["method"].get<std::string>(), v);
}

std::string Fixed(double v) {
  if (!std::isfinite(v)) return "";
  char b[32];
  std::snprintf(b, sizeof(b), "%.2f", v);
  return b;
}

}  // namespace

StatusOr<CompareRun> ParseCompareRun(const std::string& arg) {
  const size_t eq = arg.find('=');
  if (eq == std::string::npos) return InvalidArgumentError("--run " + arg + ": expected LEVEL=RUN_DIR");
  CompareRun r{arg.substr(0, eq), arg.substr(eq + 1)};
  if (!IsValidName(r.level)) return InvalidArgumentError("--run " + arg + ": level: 1-32 of [A-Za-z0-9_-]");
  if (r.dir.empty()) return InvalidArgumentError("--run " + arg + ": RUN_DIR is empty");
  return r;
}

Status WriteComparison(const std::vector<CompareRun>& runs, const std::string& out_dir,
                       const std::string& gnuplot) {
  if (runs.empty()) return InvalidArgumentError("--run: give at least one LEVEL=RUN_DIR");
  std::vector<std::string> levels, methods;
  std::map<std::pair<std::string, std::string>, Cell> cells;  // (level, method)
  for (const CompareRun& r : runs) {
    ASSIGN_OR_RETURN(auto summary, ReadSummary(r.dir));
    if (std::find(levels.begin(), levels.end(), r.level) == levels.end()) levels.push_back(r.level);
    if (std::find(methods.begin(), methods.end(), summary.first) == methods.end()) {
      methods.push_back(summary.first);
    }
    Cell& c = cells[{r.level, summary.first}];
    c.steps.push_back(summary.second);
    c.dirs.push_back(r.dir);
  }
  RETURN_IF_ERROR(MakeDirs(out_dir));
  std::string md = "# Steps to win by level and method (lower is better)\n\n| level | method | runs | "
                   "steps-to-win mean | std over runs | each run |\n|---|---|---|---|---|---|\n";
  std::string csv = "level,method,runs,steps_to_win_mean,steps_to_win_std\n";
  std::vector<BarSeries> series;
  for (const std::string& m : methods) {
    BarSeries s{m, {}, {}};
    for (const std::string& l : levels) {
      auto it = cells.find({l, m});
      if (it == cells.end()) {
        s.mean.push_back(NAN);
        s.err.push_back(NAN);
        continue;
      }
      const double mean = Mean(it->second.steps);
      const double sd = it->second.steps.size() > 1 ? SampleStd(it->second.steps) : NAN;
      std::string each;
      for (double v : it->second.steps) each += (each.empty() ? "" : ", ") + Fixed(v);
      md += "| " + l + " | " + m + " | " + std::to_string(it->second.steps.size()) + " | " +
            Fixed(mean) + " | " + Fixed(sd) + " | " + each + " |\n";
      csv += l + "," + m + "," + std::to_string(it->second.steps.size()) + "," + Fixed(mean) + "," +
             Fixed(sd) + "\n";
      s.mean.push_back(mean);
      s.err.push_back(sd);
    }
    series.push_back(std::move(s));
  }
  RETURN_IF_ERROR(WriteFileAtomically(out_dir + "/compare.md", md));
  RETURN_IF_ERROR(WriteFileAtomically(out_dir + "/compare.csv", csv));
  if (gnuplot.empty()) return Status::Ok();
  BarPanel panel{"Steps to win (lower is better)", "steps to win", levels, series};
  ASSIGN_OR_RETURN(std::string png, RenderBarChart(gnuplot, {panel}, 800, 500));
  return WriteFileAtomically(out_dir + "/compare.png", png);
}

}  // namespace mixture::study
