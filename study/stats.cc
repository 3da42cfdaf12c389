#include "study/stats.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numeric>
#include <string>

#include <boost/math/distributions/fisher_f.hpp>
#include <boost/math/distributions/normal.hpp>
#include <boost/math/distributions/students_t.hpp>

namespace mixture::study {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// A value in messages: "103", "0.25", "nan".
std::string Num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.6g", v);
  return buf;
}

Status CheckFinite(const std::vector<double>& x, const char* what) {
  for (size_t i = 0; i < x.size(); ++i) {
    if (!std::isfinite(x[i])) {
      return InvalidArgumentError(std::string(what) + ": value " + std::to_string(i) + " is " +
                                  Num(x[i]) + " (NaN or infinite)");
    }
  }
  return Status::Ok();
}

Status CheckPaired(const std::vector<double>& x, const std::vector<double>& y, size_t min_n,
                   const char* what) {
  if (x.size() != y.size()) {
    return InvalidArgumentError(std::string(what) + ": " + std::to_string(x.size()) + " vs " +
                                std::to_string(y.size()) + " values, pairs need equal counts");
  }
  if (x.size() < min_n) {
    return InvalidArgumentError(std::string(what) + ": too few pairs (" +
                                std::to_string(x.size()) + ", needs " + std::to_string(min_n) +
                                ")");
  }
  RETURN_IF_ERROR(CheckFinite(x, what));
  return CheckFinite(y, what);
}

// Upper-tail probability of the standard normal (and lower tail for negative z) without
// cancellation: Boost's complement.
double NormalUpper(double z) {
  return boost::math::cdf(boost::math::complement(boost::math::normal(), z));
}

// cc[0] + cc[1] x + ... + cc[n-1] x^(n-1) (AS 181's poly).
double Poly(const double* cc, int n, double x) {
  double p = 0;
  for (int j = n - 1; j >= 0; --j) p = p * x + cc[j];
  return p;
}

// The AS R94 coefficients a[1..n/2] (a[0] unused) for a sample of n >= 3.
std::vector<double> ShapiroWilkCoefficients(int n) {
  static const double c1[6] = {0., .221157, -.147981, -2.07119, 4.434685, -2.706056};
  static const double c2[6] = {0., .042981, -.293762, -1.752461, 5.682633, -3.582633};
  const int nn2 = n / 2;
  std::vector<double> a(nn2 + 1, 0.0);
  if (n == 3) {
    a[1] = std::sqrt(0.5);
    return a;
  }
  const double an = n;
  double summ2 = 0;
  for (int i = 1; i <= nn2; ++i) {
    a[i] = boost::math::quantile(boost::math::normal(), (i - .375) / (an + .25));
    summ2 += a[i] * a[i];
  }
  summ2 *= 2.;
  const double ssumm2 = std::sqrt(summ2);
  const double rsn = 1. / std::sqrt(an);
  const double a1 = Poly(c1, 6, rsn) - a[1] / ssumm2;
  int i1;
  double fac;
  if (n > 5) {
    i1 = 3;
    const double a2 = -a[2] / ssumm2 + Poly(c2, 6, rsn);
    fac = std::sqrt((summ2 - 2. * (a[1] * a[1]) - 2. * (a[2] * a[2])) /
                    (1. - 2. * (a1 * a1) - 2. * (a2 * a2)));
    a[2] = a2;
  } else {
    i1 = 2;
    fac = std::sqrt((summ2 - 2. * (a[1] * a[1])) / (1. - 2. * (a1 * a1)));
  }
  a[1] = a1;
  for (int i = i1; i <= nn2; ++i) a[i] /= -fac;
  return a;
}

// Royston's p-value of W (1 - W = w1) for n >= 4.
double ShapiroWilkP(int n, double w1) {
  static const double g[2] = {-2.273, .459};
  static const double c3[4] = {.544, -.39978, .025054, -6.714e-4};
  static const double c4[4] = {1.3822, -.77857, .062767, -.0020322};
  static const double c5[4] = {-1.5861, -.31082, -.083751, .0038915};
  static const double c6[3] = {-.4803, -.082676, .0030302};
  const double an = n;
  double y = std::log(w1);
  double m, s;
  if (n <= 11) {
    const double gamma = Poly(g, 2, an);
    if (y >= gamma) return 1e-99;  // as R: W too small for the approximation, "obviously" 0
    y = -std::log(gamma - y);
    m = Poly(c3, 4, an);
    s = std::exp(Poly(c4, 4, an));
  } else {
    const double xx = std::log(an);
    m = Poly(c5, 4, xx);
    s = std::exp(Poly(c6, 3, xx));
  }
  return NormalUpper((y - m) / s);
}

// Average ranks (1-based) of `x`, ties sharing the mean of their positions.
std::vector<double> Ranks(const std::vector<double>& x, bool* ties, double* tie_term) {
  std::vector<size_t> order(x.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return x[a] < x[b]; });
  std::vector<double> ranks(x.size());
  *ties = false;
  *tie_term = 0;  // sum over tie groups of (t^3 - t)
  for (size_t i = 0; i < order.size();) {
    size_t j = i;
    while (j + 1 < order.size() && x[order[j + 1]] == x[order[i]]) ++j;
    const double rank = (i + j) / 2.0 + 1.0;
    for (size_t k = i; k <= j; ++k) ranks[order[k]] = rank;
    const double t = static_cast<double>(j - i + 1);
    if (t > 1) {
      *ties = true;
      *tie_term += t * t * t - t;
    }
    i = j + 1;
  }
  return ranks;
}

// P(V <= v) of the signed-rank statistic of n untied non-zero differences (R's psignrank):
// the number of subsets of {1..n} with sum <= v over 2^n. Counts stay below 2^53 for n < 50.
double SignRankCdf(int v, int n) {
  const int max_sum = n * (n + 1) / 2;
  if (v < 0) return 0.0;
  if (v >= max_sum) return 1.0;
  std::vector<double> count(max_sum + 1, 0.0);
  count[0] = 1;
  for (int k = 1; k <= n; ++k) {
    for (int s = max_sum; s >= k; --s) count[s] += count[s - k];
  }
  double below = 0;
  for (int s = 0; s <= v; ++s) below += count[s];
  return below / std::ldexp(1.0, n);
}

}  // namespace

const char* const kTlxSubscaleNames[kTlxSubscales] = {"mental", "physical",    "temporal",
                                                      "performance", "effort", "frustration"};

double Mean(const std::vector<double>& x) {
  if (x.empty()) return kNaN;
  return std::accumulate(x.begin(), x.end(), 0.0) / x.size();
}

double SampleStd(const std::vector<double>& x) {
  if (x.size() < 2) return kNaN;
  const double m = Mean(x);
  double ss = 0;
  for (double v : x) ss += (v - m) * (v - m);
  return std::sqrt(ss / (x.size() - 1));
}

double Median(std::vector<double> x) {
  if (x.empty()) return kNaN;
  std::sort(x.begin(), x.end());
  const size_t h = x.size() / 2;
  return x.size() % 2 ? x[h] : (x[h - 1] + x[h]) / 2;
}

StatusOr<ShapiroWilkResult> ShapiroWilk(std::vector<double> x) {
  const int n = static_cast<int>(x.size());
  if (n < 3 || n > 5000) {
    return InvalidArgumentError("Shapiro-Wilk: sample size " + std::to_string(n) +
                                " outside [3, 5000]");
  }
  RETURN_IF_ERROR(CheckFinite(x, "Shapiro-Wilk"));
  std::sort(x.begin(), x.end());
  const double range = x[n - 1] - x[0];
  if (range < 1e-10) return InvalidArgumentError("Shapiro-Wilk: all values are identical");
  const std::vector<double> a = ShapiroWilkCoefficients(n);
  // W is the squared correlation between the sorted data and the antisymmetric coefficients
  // (-a[1], -a[2], ..., a[2], a[1]); computed as 1 - W to keep precision near W = 1.
  std::vector<double> c(n, 0.0);
  for (int i = 0, j = n - 1; i < j; ++i, --j) {
    c[i] = -a[i + 1];
    c[j] = a[i + 1];
  }
  const double ca = Mean(c);
  double xm = 0;
  for (double v : x) xm += v / range;
  xm /= n;
  double ssa = 0, ssx = 0, sax = 0;
  for (int i = 0; i < n; ++i) {
    const double asa = c[i] - ca, xsx = x[i] / range - xm;
    ssa += asa * asa;
    ssx += xsx * xsx;
    sax += asa * xsx;
  }
  const double ssassx = std::sqrt(ssa * ssx);
  const double w1 = (ssassx - sax) * (ssassx + sax) / (ssa * ssx);
  ShapiroWilkResult r;
  r.n = n;
  r.w = 1. - w1;
  if (n == 3) {  // exact: p = 6/pi (asin(sqrt(W)) - asin(sqrt(3/4)))
    const double pi6 = 6. / M_PI, stqr = M_PI / 3.;
    r.p = std::clamp(pi6 * (std::asin(std::sqrt(r.w)) - stqr), 0.0, 1.0);
  } else {
    r.p = ShapiroWilkP(n, w1);
  }
  return r;
}

StatusOr<LeveneResult> Levene(const std::vector<std::vector<double>>& groups,
                              LeveneCenter center) {
  const int k = static_cast<int>(groups.size());
  if (k < 2) return InvalidArgumentError("Levene: needs at least 2 groups, got " +
                                         std::to_string(k));
  std::vector<std::vector<double>> z(k);
  int total = 0;
  for (int g = 0; g < k; ++g) {
    if (groups[g].size() < 2) {
      return InvalidArgumentError("Levene: group " + std::to_string(g) + " has too few values (" +
                                  std::to_string(groups[g].size()) + ", needs 2)");
    }
    RETURN_IF_ERROR(CheckFinite(groups[g], "Levene"));
    const double c = center == LeveneCenter::kMean ? Mean(groups[g]) : Median(groups[g]);
    for (double v : groups[g]) z[g].push_back(std::fabs(v - c));
    total += static_cast<int>(groups[g].size());
  }
  // One-way ANOVA on the absolute deviations.
  double grand = 0;
  for (const auto& zg : z) grand += std::accumulate(zg.begin(), zg.end(), 0.0);
  grand /= total;
  double between = 0, within = 0;
  for (const auto& zg : z) {
    const double m = Mean(zg);
    between += zg.size() * (m - grand) * (m - grand);
    for (double v : zg) within += (v - m) * (v - m);
  }
  if (within <= 0) {
    return InvalidArgumentError("Levene: every group's deviations are constant (F undefined)");
  }
  LeveneResult r;
  r.df1 = k - 1;
  r.df2 = total - k;
  r.f = (between / r.df1) / (within / r.df2);
  r.p = boost::math::cdf(boost::math::complement(boost::math::fisher_f(r.df1, r.df2), r.f));
  return r;
}

StatusOr<PairedTTestResult> PairedTTest(const std::vector<double>& x,
                                        const std::vector<double>& y, double confidence) {
  RETURN_IF_ERROR(CheckPaired(x, y, 2, "paired t-test"));
  if (!(confidence > 0 && confidence < 1)) {
    return InvalidArgumentError("paired t-test: confidence " + Num(confidence) +
                                " outside (0, 1)");
  }
  std::vector<double> d(x.size());
  for (size_t i = 0; i < x.size(); ++i) d[i] = x[i] - y[i];
  PairedTTestResult r;
  r.n = static_cast<int>(d.size());
  r.df = r.n - 1;
  r.mean_diff = Mean(d);
  const double sd = SampleStd(d);
  const double se = sd / std::sqrt(static_cast<double>(r.n));
  // As R's t.test: differences constant up to rounding leave t undefined.
  if (se == 0 || se < 10 * std::numeric_limits<double>::epsilon() * std::fabs(r.mean_diff)) {
    return InvalidArgumentError("paired t-test: the differences are constant (sd 0)");
  }
  r.t = r.mean_diff / se;
  const boost::math::students_t dist(r.df);
  r.p = 2 * boost::math::cdf(boost::math::complement(dist, std::fabs(r.t)));
  const double q = boost::math::quantile(boost::math::complement(dist, (1 - confidence) / 2));
  r.ci_low = r.mean_diff - q * se;
  r.ci_high = r.mean_diff + q * se;
  r.cohen_dz = r.mean_diff / sd;
  return r;
}

StatusOr<WilcoxonResult> WilcoxonSignedRank(const std::vector<double>& x,
                                            const std::vector<double>& y) {
  RETURN_IF_ERROR(CheckPaired(x, y, 1, "Wilcoxon signed-rank"));
  WilcoxonResult r;
  std::vector<double> d, abs_d;
  for (size_t i = 0; i < x.size(); ++i) {
    const double v = x[i] - y[i];
    if (v == 0) {
      ++r.zeros;
      continue;
    }
    d.push_back(v);
    abs_d.push_back(std::fabs(v));
  }
  r.n = static_cast<int>(d.size());
  if (r.n == 0) return InvalidArgumentError("Wilcoxon signed-rank: every difference is zero");
  double tie_term = 0;
  const std::vector<double> ranks = Ranks(abs_d, &r.ties, &tie_term);
  for (int i = 0; i < r.n; ++i) {
    if (d[i] > 0) r.v += ranks[i];
  }
  const double n = r.n;
  const double centre = n * (n + 1) / 4;
  const double sigma = std::sqrt(n * (n + 1) * (2 * n + 1) / 24 - tie_term / 48);
  const double z0 = r.v - centre;
  const double correction = z0 > 0 ? 0.5 : (z0 < 0 ? -0.5 : 0.0);
  r.z = (z0 - correction) / sigma;
  r.r = r.z / std::sqrt(n);
  r.exact = r.n < 50 && !r.ties && r.zeros == 0;
  if (r.exact) {
    // Two-sided: twice the tail on v's side of the centre (as R); the upper tail P(V >= v) is
    // P(V <= n(n+1)/2 - v) by symmetry, which keeps small tails precise.
    const int v = static_cast<int>(std::lround(r.v));
    const int max_sum = r.n * (r.n + 1) / 2;
    const double tail = r.v > centre ? SignRankCdf(max_sum - v, r.n) : SignRankCdf(v, r.n);
    r.p = std::min(1.0, 2 * tail);
  } else {
    r.p = std::min(1.0, 2 * NormalUpper(std::fabs(r.z)));
  }
  return r;
}

StatusOr<double> RawTlx(const std::array<double, kTlxSubscales>& subscales) {
  double sum = 0;
  for (int i = 0; i < kTlxSubscales; ++i) {
    const double v = subscales[i];
    if (!std::isfinite(v) || v < 0 || v > 100) {
      return InvalidArgumentError(std::string("TLX ") + kTlxSubscaleNames[i] + " is " +
                                  Num(v) + ", outside [0, 100]");
    }
    sum += v;
  }
  return sum / kTlxSubscales;
}

StatusOr<double> SusScore(const std::array<int, kSusItems>& answers) {
  int sum = 0;
  for (int i = 0; i < kSusItems; ++i) {
    const int x = answers[i];
    if (x < 1 || x > 5) {
      return InvalidArgumentError("SUS item " + std::to_string(i + 1) + " is " +
                                  std::to_string(x) + ", outside 1-5");
    }
    sum += i % 2 == 0 ? x - 1 : 5 - x;  // items 1, 3, ... (index 0, 2, ...) are positive
  }
  return 2.5 * sum;
}

namespace {

// The row of a comparison of the two conditions, before its test runs.
TestRow Comparison(const std::string& measure, const std::string& level,
                   const PairedValues& pairs) {
  TestRow row;
  row.measure = measure;
  row.level = level;
  row.n = static_cast<int>(pairs.nocomm.size());
  row.nocomm_mean = Mean(pairs.nocomm);
  row.withcomm_mean = Mean(pairs.withcomm);
  row.change_percent = row.withcomm_mean != 0
                           ? 100 * (row.nocomm_mean - row.withcomm_mean) / row.withcomm_mean
                           : TestRow::kNaN;
  return row;
}

}  // namespace

void QuestionnaireTests(const std::string& measure, const PairedValues& pairs,
                        std::vector<TestRow>* rows) {
  const TestRow base = Comparison(measure, "all", pairs);
  std::vector<double> diff;
  for (size_t i = 0; i < pairs.nocomm.size(); ++i) {
    diff.push_back(pairs.nocomm[i] - pairs.withcomm[i]);
  }
  TestRow sw = base;
  sw.test = "shapiro_wilk_differences";
  sw.statistic_name = "W";
  if (auto r = ShapiroWilk(diff); r.ok()) {
    sw.statistic = r->w, sw.p = r->p;
  } else {
    sw.note = r.status().message();
  }
  rows->push_back(sw);
  for (auto center : {LeveneCenter::kMean, LeveneCenter::kMedian}) {
    TestRow lv = base;
    lv.test = center == LeveneCenter::kMean ? "levene_mean" : "levene_median";
    lv.statistic_name = "F";
    if (auto r = Levene({pairs.nocomm, pairs.withcomm}, center); r.ok()) {
      lv.statistic = r->f, lv.df1 = r->df1, lv.df2 = r->df2, lv.p = r->p;
    } else {
      lv.note = r.status().message();
    }
    rows->push_back(lv);
  }
  TestRow t = base;
  t.test = "paired_t";
  t.statistic_name = "t";
  t.effect_name = "cohen_dz";
  if (auto r = PairedTTest(pairs.nocomm, pairs.withcomm); r.ok()) {
    t.statistic = r->t, t.df1 = r->df, t.p = r->p, t.effect = r->cohen_dz;
  } else {
    t.note = r.status().message();
  }
  rows->push_back(t);
}

TestRow WilcoxonRow(const std::string& measure, const std::string& level,
                    const PairedValues& pairs) {
  TestRow w = Comparison(measure, level, pairs);
  w.test = "wilcoxon_signed_rank";
  w.statistic_name = "V";
  w.effect_name = "r";
  if (auto r = WilcoxonSignedRank(pairs.nocomm, pairs.withcomm); r.ok()) {
    w.statistic = r->v, w.p = r->p, w.effect = r->r;
    w.note = std::string(r->exact ? "exact" : "normal approximation") +
             (r->zeros ? ", " + std::to_string(r->zeros) + " zero differences dropped" : "");
  } else {
    w.note = r.status().message();
  }
  return w;
}

// A measure whose every value is the same up to 1e-3 of its size (a step's wall time in tick
// mode: the tick) is constant by construction: reported, not tested.
TestRow PerformanceTestRow(const std::string& measure, const std::string& level, const PairedValues& pairs) {
  std::vector<double> all = pairs.nocomm;
  all.insert(all.end(), pairs.withcomm.begin(), pairs.withcomm.end());
  if (all.size() >= 2) {
    const auto [lo, hi] = std::minmax_element(all.begin(), all.end());
    if (*hi - *lo <= 1e-3 * std::max(std::fabs(*hi), std::fabs(*lo))) {
      TestRow row = WilcoxonRow(measure, level, pairs);  // its n, means and change
      row.statistic = row.p = row.effect = TestRow::kNaN;
      row.test = "not_tested";
      char value[32];
      std::snprintf(value, sizeof(value), "%.4g", *lo);
      row.note = std::string("constant by construction (every value ") + value + "): not tested";
      return row;
    }
  }
  return WilcoxonRow(measure, level, pairs);
}

}  // namespace mixture::study
