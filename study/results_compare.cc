// The paper's claim put to the test (issue 31 §3): per preset, MixTURE against each baseline,
// the difference of their seeds' final numbers with its 95 % Welch interval (study/results.h).
#include <cmath>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <boost/math/distributions/students_t.hpp>

#include "study/results.h"

namespace mixture::study {
namespace {

double MeanOf(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? 0 : s / static_cast<double>(v.size());
}

double VarianceOf(const std::vector<double>& v) {  // the sample variance
  const double m = MeanOf(v);
  double s = 0;
  for (double x : v) s += (x - m) * (x - m);
  return v.size() < 2 ? 0 : s / static_cast<double>(v.size() - 1);
}

std::string Fixed2(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.2f", v);
  return buf;
}

}  // namespace

WelchDifference WelchInterval95(const std::vector<double>& a, const std::vector<double>& b) {
  WelchDifference w;
  w.n_a = static_cast<int>(a.size());
  w.n_b = static_cast<int>(b.size());
  w.difference = MeanOf(b) - MeanOf(a);
  w.half_width = NAN;
  w.df = NAN;
  if (w.n_a < 2 || w.n_b < 2) return w;
  const double qa = VarianceOf(a) / w.n_a, qb = VarianceOf(b) / w.n_b;
  const double se2 = qa + qb;
  if (se2 <= 0) {  // both sets of seeds identical within: no spread to test against
    w.half_width = 0;
    w.df = w.n_a + w.n_b - 2;
    return w;
  }
  w.df = se2 * se2 / (qa * qa / (w.n_a - 1) + qb * qb / (w.n_b - 1));
  const boost::math::students_t dist(w.df);
  w.half_width = boost::math::quantile(boost::math::complement(dist, 0.025)) * std::sqrt(se2);
  return w;
}

std::string ComparisonMarkdown(const std::vector<ResultCell>& cells) {
  // preset -> method -> the finished seeds' final numbers, in the cells' order.
  std::map<std::string, std::map<std::string, std::vector<double>>> by;
  std::vector<std::string> presets;
  for (const ResultCell& c : cells) {
    if (!c.finished) continue;
    if (!by.count(c.preset)) presets.push_back(c.preset);
    by[c.preset][c.method].push_back(c.steps_to_win_mean);
  }
  std::string md;
  for (const std::string& preset : presets) {
    const auto mixture = by[preset].find("mixture");
    if (mixture == by[preset].end() || mixture->second.size() < 2) continue;
    for (const std::string method : {"ma_gail", "nc_ma_gail", "bc_dc", "marl"}) {
      const auto base = by[preset].find(method);
      if (base == by[preset].end() || base->second.size() < 2) continue;
      const WelchDifference w = WelchInterval95(mixture->second, base->second);
      const std::string verdict = w.difference - w.half_width > 0   ? "MixTURE better"
                                  : w.difference + w.half_width < 0 ? "**" + method + " better**"
                                                                    : "not distinguishable";
      const auto pm = PaperStepsToWin(preset, "mixture"), pb = PaperStepsToWin(preset, method);
      const std::string paper = pm && pb ? (*pb > *pm ? "MixTURE better (" : "MixTURE not better (") +
                                               Fixed2(*pb - *pm) + ")"
                                         : "–";
      md += "| " + preset + " | " + method + " | " + Fixed2(MeanOf(mixture->second)) + " (" +
            std::to_string(w.n_a) + ") | " + Fixed2(MeanOf(base->second)) + " (" + std::to_string(w.n_b) +
            ") | " + Fixed2(w.difference) + " ± " + Fixed2(w.half_width) + " | " + verdict + " | " + paper +
            " |\n";
    }
  }
  if (md.empty()) return "";
  return "MixTURE against each baseline (presets where both have at least two seeds): the "
         "baseline's mean steps-to-win minus MixTURE's, ± the half-width of the 95 % Welch interval "
         "(positive: MixTURE needs fewer steps), and what the paper's Table 1 says of the same pair:\n\n"
         "| preset | baseline | MixTURE (seeds) | baseline (seeds) | baseline − MixTURE | our data | the paper |\n"
         "|---|---|---|---|---|---|---|\n" + md;
}

std::string ReferenceComparisonMarkdown(const std::vector<ResultCell>& reference,
                                        const std::vector<ResultCell>& table1) {
  std::map<std::string, std::vector<double>> ref, fixed, mixture;
  std::vector<std::string> presets;
  for (const ResultCell& c : reference) {
    if (!c.finished || c.method != "bc_dc") continue;
    if (!ref.count(c.preset)) presets.push_back(c.preset);
    ref[c.preset].push_back(c.steps_to_win_mean);
  }
  for (const ResultCell& c : table1) {
    if (!c.finished) continue;
    if (c.method == "bc_dc") fixed[c.preset].push_back(c.steps_to_win_mean);
    if (c.method == "mixture") mixture[c.preset].push_back(c.steps_to_win_mean);
  }
  auto cell = [](const std::vector<double>& v) {
    if (v.empty()) return std::string("–");
    const SeedInterval iv = MeanInterval95(v);
    return Fixed2(iv.mean) + (v.size() > 1 ? " ± " + Fixed2(iv.half_width) : "") + " (" + std::to_string(v.size()) + ")";
  };
  auto inside = [](const std::vector<double>& v, std::optional<double> paper) {
    if (!paper || v.size() < 2) return std::string("–");
    const SeedInterval iv = MeanInterval95(v);
    return std::string(std::fabs(*paper - iv.mean) <= iv.half_width ? "inside" : "outside");
  };
  std::string md;
  for (const std::string& p : presets) {
    const auto paper = PaperStepsToWin(p, "bc_dc");
    const WelchDifference w = WelchInterval95(mixture[p], ref[p]);
    const std::string diff = w.n_a >= 2 && w.n_b >= 2 ? Fixed2(w.difference) + " ± " + Fixed2(w.half_width) : "–";
    md += "| " + p + " | " + (paper ? Fixed2(*paper) : "–") + " | " + cell(ref[p]) + " | " + inside(ref[p], paper) +
          " | " + cell(fixed[p]) + " | " + inside(fixed[p], paper) + " | " + cell(mixture[p]) + " | " + diff + " |\n";
  }
  if (md.empty()) return "";
  return "BC+DC as the reference ran it beside the paper's BC+DC, our fixed BC+DC and our MixTURE (Table 1 "
         "cells, docs/results.md): mean ± 95 % t interval over seeds (seeds), whether the paper's value is inside "
         "each interval, and the reference BC+DC's mean minus MixTURE's ± its 95 % Welch interval (positive: "
         "MixTURE needs fewer steps):\n\n"
         "| preset | paper BC+DC | BC+DC, reference (Q2) | paper inside | BC+DC, fixed | paper inside | MixTURE | "
         "reference BC+DC − MixTURE |\n|---|---|---|---|---|---|---|---|\n" + md;
}

}  // namespace mixture::study
