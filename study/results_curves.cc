// The learning curves of one preset (the paper's Fig. 2) and `mixture results` as one call.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>

#include "common/file_util.h"
#include "study/plot.h"
#include "study/results.h"
#include "study/stats.h"

namespace mixture::study {
namespace {

namespace fs = std::filesystem;

std::string Num(double v) {
  if (!std::isfinite(v)) return "NaN";
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.10g", v);
  return buf;
}

// One method's curve: per iteration that every seed evaluated, the mean env steps, the mean
// steps-to-win and its min and max over the seeds.
struct MethodCurve {
  std::string method;
  int seeds = 0;
  std::vector<std::array<double, 4>> rows;  // x, mean, min, max
};

MethodCurve Aggregate(const std::string& method, const std::vector<const ResultCell*>& seeds) {
  MethodCurve m{method, static_cast<int>(seeds.size()), {}};
  std::map<int64_t, std::vector<const CurvePoint*>> by_iteration;
  for (const ResultCell* c : seeds) {
    for (const CurvePoint& p : c->curve) by_iteration[p.iteration].push_back(&p);
  }
  for (const auto& [it, points] : by_iteration) {
    if (points.size() != seeds.size()) continue;
    std::vector<double> x, y;
    for (const CurvePoint* p : points) {
      x.push_back(static_cast<double>(p->env_steps));
      y.push_back(p->steps_to_win);
    }
    m.rows.push_back({Mean(x), Mean(y), *std::min_element(y.begin(), y.end()),
                      *std::max_element(y.begin(), y.end())});
  }
  return m;
}

// The curves of `preset`: finished cells with env steps, by method in the cells' order.
std::vector<MethodCurve> PresetCurves(const std::vector<ResultCell>& cells,
                                      const std::string& preset) {
  std::vector<std::string> methods;
  std::map<std::string, std::vector<const ResultCell*>> seeds;
  for (const ResultCell& c : cells) {
    if (c.preset != preset || !c.finished || c.env_steps == 0 || c.curve.empty()) continue;
    if (!seeds.count(c.method)) methods.push_back(c.method);
    seeds[c.method].push_back(&c);
  }
  std::vector<MethodCurve> out;
  for (const std::string& m : methods) {
    MethodCurve curve = Aggregate(m, seeds[m]);
    if (!curve.rows.empty()) out.push_back(std::move(curve));
  }
  return out;
}

}  // namespace

StatusOr<std::string> CurvesScript(const std::vector<ResultCell>& cells,
                                   const std::string& preset) {
  const std::vector<MethodCurve> curves = PresetCurves(cells, preset);
  if (curves.empty()) {
    return InvalidArgumentError(preset + ": no finished run with evaluations and env steps to plot");
  }
  std::string s =
      "set terminal pngcairo noenhanced size 900,560 font 'Sans,10'\nset output\nset grid\n"
      "set key top right\nset xlabel 'environment steps'\n"
      "set ylabel 'evaluation steps to win (100 episodes; lower is better)'\n"
      "set style fill transparent solid 0.2 noborder\n";
  s += "set title " + GnuplotString(preset + ": mean over seeds, band min-max") + "\n";
  std::string plot = "plot ";
  for (size_t k = 0; k < curves.size(); ++k) {
    const MethodCurve& m = curves[k];
    const std::string block = "$m" + std::to_string(k), lc = " lc " + std::to_string(k + 1);
    s += block + " << EOD\n";
    for (const auto& r : m.rows) s += Num(r[0]) + " " + Num(r[1]) + " " + Num(r[2]) + " " + Num(r[3]) + "\n";
    s += "EOD\n";
    const std::string title = m.method + " (" + std::to_string(m.seeds) + " seed" +
                              (m.seeds == 1 ? ")" : "s)");
    plot += std::string(k ? ", " : "") + block + " using 1:3:4 with filledcurves" + lc + " notitle, " +
            block + " using 1:2 with linespoints lw 2 pt 7 ps 0.5" + lc + " title " +
            GnuplotString(title);
    if (auto paper = PaperStepsToWin(preset, m.method)) {
      plot += ", " + Num(*paper) + " with lines dt 2" + lc + " title " +
              GnuplotString(m.method + ": the paper's Table 1, " + Num(*paper));
    }
  }
  return s + plot + "\n";
}

StatusOr<std::string> RenderCurves(const std::string& gnuplot,
                                   const std::vector<ResultCell>& cells,
                                   const std::string& preset) {
  ASSIGN_OR_RETURN(std::string script, CurvesScript(cells, preset));
  auto png = RunProgram({gnuplot}, script);
  if (!png.ok()) {
    return Status(png.status().code(),
                  png.status().message() + " (install gnuplot-nox: deploy/setup.sh)");
  }
  return png;
}

namespace {

// Every preset's curves as DIR/curves_<preset>.png; presets without a curve are skipped.
Status CurveFiles(const ResultsOptions& o, const std::vector<ResultCell>& cells,
                  std::vector<CurveFile>* links, std::vector<GeneratedFile>* files) {
  std::vector<std::string> presets;
  for (const ResultCell& c : cells) {
    if (std::find(presets.begin(), presets.end(), c.preset) == presets.end()) presets.push_back(c.preset);
  }
  for (const std::string& preset : presets) {
    if (PresetCurves(cells, preset).empty()) continue;
    ASSIGN_OR_RETURN(std::string png, RenderCurves(o.gnuplot, cells, preset));
    const std::string path = (fs::path(o.curves_dir) / ("curves_" + preset + ".png")).string();
    links->push_back({preset, path});
    files->push_back({path, std::move(png)});
  }
  return Status::Ok();
}

std::string Header(int finished, int running) {
  return "<!-- generated by `mixture results` from " + std::to_string(finished) +
         " finished and " + std::to_string(running) +
         " running runs; do not edit by hand (see \"Regenerating\") -->\n";
}

std::string DirOf(const std::string& file) { return fs::path(file).parent_path().string(); }

std::string JoinRoots(const std::vector<std::string>& roots) {
  std::string out;
  for (const std::string& r : roots) out += (out.empty() ? "" : ", ") + r;
  return out;
}

StatusOr<std::vector<ResultCell>> Load(const ResultsOptions& o) {
  if (o.runs.empty()) return InvalidArgumentError("--runs: give at least one directory");
  ASSIGN_OR_RETURN(std::vector<ResultCell> cells, LoadCells(o.runs, o.set));
  if (cells.empty()) return NotFoundError(JoinRoots(o.runs) + ": no run directories or archived cells");
  return cells;
}

StatusOr<std::vector<GeneratedFile>> Generate(const ResultsOptions& o, const std::vector<ResultCell>& cells) {
  int finished = 0, running = 0;
  for (const ResultCell& c : cells) ++(c.finished ? finished : running);
  std::vector<GeneratedFile> files;
  std::vector<CurveFile> links;
  if (!o.curves_dir.empty()) RETURN_IF_ERROR(CurveFiles(o, cells, &links, &files));
  if (!o.summary_png.empty()) {
    ASSIGN_OR_RETURN(std::string script, SummaryScript(cells));
    auto png = RunProgram({o.gnuplot}, script);
    if (!png.ok()) {
      return Status(png.status().code(), png.status().message() + " (install gnuplot-nox: deploy/setup.sh)");
    }
    files.push_back({o.summary_png, std::move(*png)});
  }
  std::string extra;
  if (!o.compare_with.empty()) {
    ASSIGN_OR_RETURN(std::vector<ResultCell> table1, LoadCells(o.compare_with, "table1"));
    if (const std::string md = ReferenceComparisonMarkdown(cells, table1); !md.empty()) extra = "\n" + md;
  }
  if (!o.out.empty()) {
    files.push_back({o.out, Header(finished, running) + ResultsMarkdown(cells, links, DirOf(o.out)) + extra});
  }
  if (!o.update.empty()) {
    ASSIGN_OR_RETURN(std::string text, ReadFile(o.update));
    const std::string md = Header(finished, running) + ResultsMarkdown(cells, links, DirOf(o.update)) + extra;
    ASSIGN_OR_RETURN(std::string updated, ReplaceResultsBlock(text, md, o.update));
    files.push_back({o.update, std::move(updated)});
  }
  return files;
}

}  // namespace

StatusOr<std::vector<GeneratedFile>> GenerateResultFiles(const ResultsOptions& o) {
  ASSIGN_OR_RETURN(std::vector<ResultCell> cells, Load(o));
  return Generate(o, cells);
}

StatusOr<ResultsReport> WriteResults(const ResultsOptions& o) {
  if (o.out.empty() && o.update.empty() && o.curves_dir.empty() && o.archive_dir.empty() &&
      o.summary_png.empty()) {
    return InvalidArgumentError("nothing to do: give --out, --update, --curves, --summary or --archive");
  }
  ASSIGN_OR_RETURN(std::vector<ResultCell> cells, Load(o));
  ResultsReport report;
  for (const ResultCell& c : cells) ++(c.finished ? report.finished : report.running);
  if (!o.archive_dir.empty()) RETURN_IF_ERROR(ArchiveCells(cells, o.archive_dir, o.commit, &report.written));
  ASSIGN_OR_RETURN(std::vector<GeneratedFile> files, Generate(o, cells));
  for (const GeneratedFile& f : files) {
    const std::string dir = DirOf(f.path);
    if (!dir.empty()) RETURN_IF_ERROR(MakeDirs(dir));
    RETURN_IF_ERROR(WriteFileAtomically(f.path, f.bytes));
    report.written.push_back(f.path);
  }
  return report;
}

}  // namespace mixture::study
