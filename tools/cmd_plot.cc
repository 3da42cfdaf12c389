// `mixture plot`: a run's learning curve (steps-to-win against env steps) as a PNG.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "common/csv.h"
#include "common/file_util.h"
#include "study/plot.h"
#include "tools/commands.h"

namespace mixture::tools {
namespace {

struct PlotFlags {
  std::string csv, out, title;
};

// Points (env steps, steps-to-win) from a trainer metrics.csv, an eval service evals.csv, or
// a `top --csv` recording (the eval rows).
StatusOr<std::vector<std::pair<double, double>>> CurvePoints(const std::string& path) {
  ASSIGN_OR_RETURN(std::string text, ReadFile(path));
  std::istringstream in(text);
  std::string line;
  if (!std::getline(in, line)) return InvalidArgumentError(path + ": empty file");
  const auto header = SplitCsvLine(line);
  auto col = [&](const std::string& name) {
    for (size_t i = 0; i < header.size(); ++i) if (header[i] == name) return static_cast<int>(i);
    return -1;
  };
  std::vector<std::pair<double, double>> pts;
  int row = 1;
  if (col("metric") >= 0 && col("value") >= 0) {  // top --csv (long format)
    const int src = col("source"), step = col("step"), metric = col("metric"), value = col("value");
    std::map<std::pair<std::string, long long>, std::pair<double, double>> evals;  // (source, step)
    while (std::getline(in, line)) {
      ++row;
      const auto c = SplitCsvLine(line);
      if (c.size() < header.size()) return InvalidArgumentError(path + ":" + std::to_string(row) + ": short row");
      if (c[src].rfind("eval/", 0) != 0) continue;
      auto& p = evals[{c[src], std::atoll(c[step].c_str())}];
      if (c[metric] == "eval_env_steps") p.first = std::atof(c[value].c_str());
      if (c[metric] == "eval_steps_to_win") p.second = std::atof(c[value].c_str());
    }
    for (const auto& [k, p] : evals) if (k.second >= 0 && p.second > 0) pts.push_back(p);
  } else {
    const int x = col("env_steps");
    int y = col("eval_steps_to_win");
    if (x < 0 || y < 0) {
      return InvalidArgumentError(path + ": needs columns env_steps and eval_steps_to_win "
                                  "(metrics.csv, evals.csv) or a `mixture top --csv` recording");
    }
    while (std::getline(in, line)) {
      ++row;
      const auto c = SplitCsvLine(line);
      if (static_cast<int>(c.size()) <= std::max(x, y)) {
        return InvalidArgumentError(path + ":" + std::to_string(row) + ": short row");
      }
      if (c[y].empty()) continue;
      pts.emplace_back(std::atof(c[x].c_str()), std::atof(c[y].c_str()));
    }
  }
  std::sort(pts.begin(), pts.end());
  if (pts.empty()) return InvalidArgumentError(path + ": no evaluations to plot");
  return pts;
}

// gnuplot runs without a shell (study::RunProgram: fork + exec), reads the script and the data
// inline on its stdin and writes the PNG to its stdout; the title is escaped as a gnuplot string,
// so no path or title reaches a command line.
Status RunPlot(const PlotFlags& f) {
  ASSIGN_OR_RETURN(auto pts, CurvePoints(f.csv));
  std::string script =
      "set terminal pngcairo size 900,560\nset output\nset grid\n"
      "set xlabel 'environment steps'\nset ylabel 'steps to win (lower is better)'\n"
      "set title " + study::GnuplotString(f.title.empty() ? f.csv : f.title) + " noenhanced\n"
      "plot '-' using 1:2 with linespoints title 'evaluation (100 episodes)'\n";
  for (const auto& [x, y] : pts) script += std::to_string(x) + " " + std::to_string(y) + "\n";
  script += "e\n";
  auto png = study::RunProgram({"gnuplot"}, script);
  if (!png.ok()) {
    return Status(png.status().code(), png.status().message() + " (install gnuplot-nox: deploy/setup.sh)");
  }
  RETURN_IF_ERROR(WriteFileAtomically(f.out, *png));
  std::printf("plot: %zu evaluations -> %s\n", pts.size(), f.out.c_str());
  return Status::Ok();
}

}  // namespace

void RegisterPlotCommand(CLI::App& app, Status* result) {
  auto pf = std::make_shared<PlotFlags>();
  auto* plot = app.add_subcommand("plot", "learning curve (steps-to-win vs env steps) as PNG, with gnuplot");
  plot->add_option("--csv", pf->csv, "metrics.csv, evals.csv or a `top --csv` recording")->required();
  plot->add_option("--out", pf->out, "PNG file")->required();
  plot->add_option("--title", pf->title, "plot title");
  plot->callback([pf, result] { *result = RunPlot(*pf); });
}

}  // namespace mixture::tools
