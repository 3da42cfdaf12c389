// PNG bar charts with error bars through gnuplot, for the report's Fig. 4 / Fig. 5. gnuplot runs
// without a shell (fork + execvp), reads the script on its stdin and writes the PNG to its
// stdout, so no path or user text reaches a command line; every string in a script is escaped.
#pragma once

#include <cmath>
#include <string>
#include <vector>

#include "common/status.h"

namespace mixture::study {

// Runs argv[0] (looked up in PATH) with `input` on its stdin; returns its stdout. Errors name
// the program and carry the last line of its stderr (NotFound when it cannot be started).
StatusOr<std::string> RunProgram(const std::vector<std::string>& argv, const std::string& input);

// `s` as a gnuplot single-quoted string: quotes doubled, control characters as spaces.
std::string GnuplotString(const std::string& s);

// One panel: groups of bars (one bar per series in each category) with +-err whiskers.
struct BarSeries {
  std::string name;
  std::vector<double> mean;  // one per category; NaN leaves a gap
  std::vector<double> err;   // whisker half-length (NaN = none)
};
struct BarPanel {
  std::string title;
  std::string ylabel;
  std::vector<std::string> categories;
  std::vector<BarSeries> series;
  // The scale's bounds (NaN = none): the axis is fixed to them where set, and whiskers are
  // clipped to them (a count's whisker does not go below 0, a 0-100 score's not above 100).
  double ymin = std::nan(""), ymax = std::nan("");
};

// A gnuplot script drawing `panels` side by side into one width x height PNG on stdout.
std::string BarChartScript(const std::vector<BarPanel>& panels, int width, int height);

// Runs `gnuplot` on BarChartScript and returns the PNG bytes.
StatusOr<std::string> RenderBarChart(const std::string& gnuplot,
                                     const std::vector<BarPanel>& panels, int width, int height);

}  // namespace mixture::study
