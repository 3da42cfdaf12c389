// The results table: the paper's Table 1, the interval over seeds, the markdown and its block.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <set>

#include <boost/math/distributions/students_t.hpp>

#include "study/results.h"
#include "study/stats.h"

namespace mixture::study {
namespace {

namespace fs = std::filesystem;

const char* const kPresets[] = {"pp_easy",   "pp_medium",  "pp_hard",  "pcp_easy", "pcp_medium",
                                "pcp_hard",  "fc_easy",    "fc_medium", "fc_hard"};
const char* const kMethods[] = {"mixture", "ma_gail", "nc_ma_gail", "bc_dc", "marl"};

// Table 1 of the paper (Seraj et al., "Mixed-Initiative Multiagent Apprenticeship Learning for
// Human Training of Robot Teams", NeurIPS 2023; the seeds file of the paper):
// steps to win, rows kMethods, columns kPresets (PP easy / medium / hard, PCP ..., FC ...).
const double kPaper[5][9] = {
    {11.16, 13.15, 28.73, 13.08, 17.27, 36.41, 22.31, 34.82, 56.49},  // MixTURE
    {11.68, 20.39, 49.08, 16.43, 44.84, 79.86, 77.46, 79.47, 80.00},  // MA-GAIL
    {17.48, 60.38, 79.52, 27.60, 77.77, 80.00, 76.49, 79.47, 79.98},  // NC MA-GAIL
    {11.84, 21.28, 46.16, 15.38, 61.54, 79.75, 38.95, 44.70, 72.87},  // BC+DC
    {15.57, 17.93, 47.40, 23.38, 56.04, 79.76, 78.77, 79.09, 80.00},  // MARL
};

// The table's row order (easy, medium, hard; PP, PCP, FC within each), as docs/results.md.
const char* const kRowOrder[] = {"pp_easy",   "pcp_easy",   "fc_easy", "pp_medium", "pcp_medium",
                                 "fc_medium", "pp_hard",    "pcp_hard", "fc_hard"};

template <size_t N>
int IndexOf(const char* const (&names)[N], const std::string& name) {
  for (size_t i = 0; i < N; ++i) if (name == names[i]) return static_cast<int>(i);
  return -1;
}

std::string Fixed(double v, int digits = 2) {
  if (!std::isfinite(v)) return "n/a";
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", digits, v);
  return buf;
}

// 875812 -> "875,812".
std::string Thousands(int64_t v) {
  std::string s = std::to_string(v);
  for (int i = static_cast<int>(s.size()) - 3; i > (s[0] == '-' ? 1 : 0); i -= 3) s.insert(i, ",");
  return s;
}

std::string Join(const std::vector<std::string>& parts, const std::string& sep) {
  std::string out;
  for (size_t i = 0; i < parts.size(); ++i) out += (i ? sep : "") + parts[i];
  return out;
}

// The distinct values of `parts` in first-seen order.
std::vector<std::string> Distinct(const std::vector<std::string>& parts) {
  std::vector<std::string> out;
  for (const auto& p : parts) if (std::find(out.begin(), out.end(), p) == out.end()) out.push_back(p);
  return out;
}

// One (preset, method) row of the table from its cells (finished and running seeds).
std::string TableRow(const std::vector<const ResultCell*>& cells) {
  std::vector<double> values, wins, steps;
  std::vector<std::string> seeds, numbers, iterations, walls, commits, running;
  double cells_std = 0;  // with one finished seed: its within-run std
  for (const ResultCell* c : cells) {
    if (!c->finished) {
      running.push_back("seed " + std::to_string(c->seed) + " running, iteration " +
                        std::to_string(c->iterations) + "/" +
                        std::to_string(c->planned_iterations));
      continue;
    }
    values.push_back(c->steps_to_win_mean);
    wins.push_back(c->win_rate);
    steps.push_back(static_cast<double>(c->env_steps));
    seeds.push_back(std::to_string(c->seed));
    numbers.push_back(Fixed(c->steps_to_win_mean));
    iterations.push_back(std::to_string(c->iterations));
    walls.push_back(Fixed(c->wall_seconds / 60, 1));
    commits.push_back(c->commit);
    cells_std = c->steps_to_win_std;
  }
  const ResultCell& first = *cells.front();
  const auto paper = PaperStepsToWin(first.preset, first.method);
  std::string row = "| " + first.preset + " | " + first.method + " | ";
  if (values.empty()) {
    return row + Join(running, "; ") + " | – | " + (paper ? Fixed(*paper) : "–") +
           " | – | – | – | – | – |\n";
  }
  const SeedInterval ci = MeanInterval95(values);
  row += std::to_string(values.size()) + " (" + Join(seeds, ", ") + ")";
  if (!running.empty()) row += "; " + Join(running, "; ");
  row += " | **" + Fixed(ci.mean) + "**";
  if (values.size() > 1) {
    row += " ± " + Fixed(ci.half_width) + " (seeds: " + Join(numbers, " / ") + ")";
  } else {  // no interval over seeds: the std of the run's own 10 x 100-episode means
    row += " (one seed, no interval; ± " + Fixed(cells_std) + " over its 10 × 100 episodes)";
  }
  row += " | " + (paper ? Fixed(*paper) : "–") + " | ";
  row += Fixed(Mean(wins), 3) + " | " + Join(Distinct(iterations), "/") + " | ";
  row += Thousands(std::llround(Mean(steps))) + " | " + Join(walls, "/") + " min | ";
  return row + Join(Distinct(commits), ", ") + " |\n";
}

std::string ImageLinks(const std::vector<CurveFile>& curve_files, const std::string& markdown_dir) {
  std::string out;
  for (const CurveFile& f : curve_files) {
    const fs::path target = fs::absolute(f.path).lexically_normal();
    const fs::path base = fs::absolute(markdown_dir.empty() ? "." : markdown_dir).lexically_normal();
    out += "![" + f.preset + " learning curves](" + target.lexically_relative(base).string() + ")\n";
  }
  return out;
}

}  // namespace

std::optional<double> PaperStepsToWin(const std::string& preset, const std::string& method) {
  const int p = IndexOf(kPresets, preset), m = IndexOf(kMethods, method);
  if (p < 0 || m < 0) return std::nullopt;
  return kPaper[m][p];
}

int PresetRank(const std::string& preset) {
  const int i = IndexOf(kRowOrder, preset);
  return i < 0 ? 100 : i;
}

int MethodRank(const std::string& method) {
  const int i = IndexOf(kMethods, method);
  return i < 0 ? 100 : i;
}

SeedInterval MeanInterval95(const std::vector<double>& values) {
  SeedInterval r;
  r.n = static_cast<int>(values.size());
  r.mean = Mean(values);
  r.half_width = NAN;
  if (r.n >= 2) {
    const boost::math::students_t dist(r.n - 1);
    const double t = boost::math::quantile(boost::math::complement(dist, 0.025));
    r.half_width = t * SampleStd(values) / std::sqrt(static_cast<double>(r.n));
  }
  return r;
}

std::string ResultsMarkdown(const std::vector<ResultCell>& cells,
                            const std::vector<CurveFile>& curve_files,
                            const std::string& markdown_dir) {
  // Rows in the cells' order (LoadCells sorts them); one per (preset, method).
  std::vector<std::vector<const ResultCell*>> rows;
  for (const ResultCell& c : cells) {
    if (rows.empty() || rows.back().front()->preset != c.preset ||
        rows.back().front()->method != c.method) {
      rows.emplace_back();
    }
    rows.back().push_back(&c);
  }
  std::string md =
      "| preset | method | seeds | steps-to-win: mean ± 95 % interval over seeds (each seed's "
      "§8.4 number) | paper | win rate | iterations | env steps (mean) | wall time per seed | "
      "commit |\n|---|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& row : rows) md += TableRow(row);
  if (const std::string comparison = ComparisonMarkdown(cells); !comparison.empty()) md += "\n" + comparison;
  std::set<std::string> offline;
  for (const ResultCell& c : cells) if (c.finished && c.env_steps == 0) offline.insert(c.method);
  if (!curve_files.empty()) {
    md += "\nLearning curves (100-episode evaluations every 10 iterations; mean over seeds, band "
          "min–max, dashed: the paper's Table 1 value";
    if (!offline.empty()) md += "; methods without env steps, such as bc_dc, are not drawn";
    md += "):\n\n" + ImageLinks(curve_files, markdown_dir);
  }
  return md;
}

StatusOr<std::string> ReplaceResultsBlock(const std::string& text, const std::string& block,
                                          const std::string& name) {
  const std::string begin = std::string(kResultsBegin) + "\n", end = std::string(kResultsEnd);
  const size_t b = text.find(begin), e = text.find(end);
  if (b == std::string::npos || e == std::string::npos) {
    return InvalidArgumentError(name + ": no '" + (b == std::string::npos ? kResultsBegin : end) +
                                "' line (the block that `mixture results --update` replaces)");
  }
  if (text.find(begin, b + 1) != std::string::npos || text.find(end, e + 1) != std::string::npos) {
    return InvalidArgumentError(name + ": the results markers appear more than once");
  }
  if (e < b) return InvalidArgumentError(name + ": '" + end + "' comes before '" + kResultsBegin + "'");
  std::string body = block;
  if (!body.empty() && body.back() != '\n') body += "\n";
  return text.substr(0, b + begin.size()) + body + text.substr(e);
}

}  // namespace mixture::study
