// `mixture results --regenerate DOCS`: every generated results file of the docs from the
// archived cells under DOCS/results/, written or (--check) compared byte for byte (issue 31 §1),
// and the Table 1 summary figure.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>

#include "common/file_util.h"
#include "study/plot.h"
#include "study/results.h"

namespace mixture::study {
namespace {

namespace fs = std::filesystem;

std::string Num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.6g", v);
  return buf;
}

// What one archive folder generates.
struct Job {
  const char* folder;    // under DOCS/results/
  const char* set;       // the protocol its cells belong to
  const char* markdown;  // under DOCS/: the file whose results block is replaced
  const char* curves;    // under DOCS/: curves_<preset>.png ("" = none)
  const char* summary;   // under DOCS/: the summary figure ("" = none)
  const char* compare;   // under DOCS/results/: Table 1 cells to compare with ("" = none)
};
constexpr Job kJobs[] = {
    {"cells", "table1", "results.md", "img", "img/table1_summary.png", ""},
    {"bc_dc_reference", "bc_dc_reference", "results_bc_dc.md", "", "", "cells"},
    {"readme", "readme", "results_readme.md", "img/readme", "", ""},
};

const std::vector<std::string>& SummaryMethods() {
  static const std::vector<std::string> m = {"mixture", "ma_gail", "nc_ma_gail", "bc_dc", "marl"};
  return m;
}

}  // namespace

StatusOr<std::string> SummaryScript(const std::vector<ResultCell>& cells) {
  std::map<std::string, std::map<std::string, std::vector<double>>> by;
  for (const ResultCell& c : cells) {
    if (c.finished) by[c.preset][c.method].push_back(c.steps_to_win_mean);
  }
  if (by.empty()) return InvalidArgumentError("no finished cell to draw in the summary figure");
  std::vector<std::string> presets;
  for (const auto& [preset, unused] : by) presets.push_back(preset);
  std::sort(presets.begin(), presets.end(), [](const std::string& a, const std::string& b) {
    return PresetRank(a) != PresetRank(b) ? PresetRank(a) < PresetRank(b) : a < b;
  });
  const int cols = 3, rows = static_cast<int>((presets.size() + cols - 1) / cols);
  std::string s = "set terminal pngcairo noenhanced size 1200," + std::to_string(330 * rows) +
                  " font 'Sans,9'\nset output\n";
  s += "set multiplot layout " + std::to_string(rows) + "," + std::to_string(cols) +
       " title 'Table 1, steps to win (lower is better). Bars: ours, the mean over seeds and its "
       "95 % t interval (seeds in brackets). Crosses: the paper' font 'Sans,11'\n";
  s += "set style fill solid 0.5 border -1\nset boxwidth 0.5\nset grid ytics\nset yrange [0:*]\n"
       "set offsets 0, 0, graph 0.08, 0\nset xrange [-0.6:4.6]\nunset key\nset xtics rotate by -25 font 'Sans,8'\n";
  const auto& methods = SummaryMethods();
  for (const std::string& preset : presets) {
    s += "set title " + GnuplotString(preset) + "\n$d << EOD\n";
    for (size_t k = 0; k < methods.size(); ++k) {
      const auto it = by[preset].find(methods[k]);
      const std::vector<double> seeds = it == by[preset].end() ? std::vector<double>{} : it->second;
      const SeedInterval iv = MeanInterval95(seeds);
      const auto paper = PaperStepsToWin(preset, methods[k]);
      const std::string label = methods[k] + "(" + std::to_string(iv.n) + ")";  // one column
      s += std::to_string(k) + " " + (iv.n ? Num(iv.mean) : "NaN") + " " +
           (iv.n > 1 && std::isfinite(iv.half_width) ? Num(iv.half_width) : "0") + " " +
           (paper ? Num(*paper) : "NaN") + " " + label + "\n";
    }
    s += "EOD\nplot $d using 1:2:xtic(5) with boxes lc rgb '#4a7ab5' title 'ours', "
         "$d using 1:2:3 with yerrorbars lc rgb 'black' pt -1 notitle, "
         "$d using 1:4 with points pt 2 ps 1.6 lw 2 lc rgb '#c0392b' title 'paper'\n";
  }
  return s + "unset multiplot\n";
}

StatusOr<RegenerateReport> RegenerateResults(const std::string& docs, const std::string& gnuplot,
                                             bool check) {
  RegenerateReport report;
  for (const Job& job : kJobs) {
    const fs::path root = fs::path(docs) / "results" / job.folder;
    std::error_code ec;
    if (!fs::is_directory(root, ec)) {
      return NotFoundError(root.string() + ": no such archive folder (the regenerated set '" +
                           std::string(job.set) + "')");
    }
    ResultsOptions o;
    o.runs = {root.string()};
    o.set = job.set;
    o.update = (fs::path(docs) / job.markdown).string();
    if (*job.curves) o.curves_dir = (fs::path(docs) / job.curves).string();
    if (*job.summary) o.summary_png = (fs::path(docs) / job.summary).string();
    if (*job.compare) o.compare_with = {(fs::path(docs) / "results" / job.compare).string()};
    o.gnuplot = gnuplot;
    ASSIGN_OR_RETURN(std::vector<GeneratedFile> files, GenerateResultFiles(o));
    for (const GeneratedFile& f : files) {
      if (check) {
        auto committed = ReadFile(f.path);
        if (!committed.ok() || *committed != f.bytes) report.differing.push_back(f.path);
        report.compared.push_back(f.path);
        continue;
      }
      RETURN_IF_ERROR(MakeDirs(fs::path(f.path).parent_path().string()));
      RETURN_IF_ERROR(WriteFileAtomically(f.path, f.bytes));
      report.written.push_back(f.path);
    }
  }
  return report;
}

}  // namespace mixture::study
