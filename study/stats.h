// The statistics of the user study (paper §5.2, RQ3): normality (Shapiro-Wilk), equal variances
// (Levene / Brown-Forsythe), paired t-test and paired Wilcoxon signed-rank test, plus the
// questionnaire scores (raw NASA-TLX, SUS). Each test follows R's implementation (shapiro.test,
// car::leveneTest, t.test(paired = TRUE), wilcox.test(paired = TRUE)) so that numbers can be
// checked against R; distributions come from Boost.Math. Inputs with fewer values than a test
// needs, NaN / infinite values or no variation give InvalidArgument naming what is wrong.
// Pure functions, thread-safe.
#pragma once

#include <array>
#include <limits>
#include <string>
#include <vector>

#include "common/status.h"

namespace mixture::study {

// Mean of `x`; NaN when `x` is empty.
double Mean(const std::vector<double>& x);
// Sample standard deviation (n - 1 in the denominator); NaN when `x` has fewer than 2 values.
double SampleStd(const std::vector<double>& x);
// Median; NaN when `x` is empty.
double Median(std::vector<double> x);

// Shapiro-Wilk W and its p-value by Royston (1995), algorithm AS R94 (as R's shapiro.test);
// n in [3, 5000], not all values equal.
struct ShapiroWilkResult {
  int n = 0;
  double w = 0;
  double p = 0;
};
StatusOr<ShapiroWilkResult> ShapiroWilk(std::vector<double> x);

// Levene's test of equal variances between groups: the one-way ANOVA F of |x - centre of its
// group|, with the group mean (Levene 1960) or median (Brown-Forsythe 1974, car::leveneTest's
// default) as centre. At least 2 groups of at least 2 values each.
enum class LeveneCenter { kMean, kMedian };
struct LeveneResult {
  double f = 0;
  int df1 = 0;  // groups - 1
  int df2 = 0;  // values - groups
  double p = 0;
};
StatusOr<LeveneResult> Levene(const std::vector<std::vector<double>>& groups,
                              LeveneCenter center);

// Paired t-test of the differences x - y (two-sided), with the `confidence` interval of the mean
// difference and Cohen's d_z = mean difference / sd of the differences. At least 2 pairs whose
// differences are not all equal.
struct PairedTTestResult {
  int n = 0;
  double t = 0;
  double df = 0;
  double p = 0;
  double mean_diff = 0;
  double ci_low = 0, ci_high = 0;
  double cohen_dz = 0;
};
StatusOr<PairedTTestResult> PairedTTest(const std::vector<double>& x,
                                        const std::vector<double>& y, double confidence = 0.95);

// Wilcoxon signed-rank test of the differences x - y (two-sided), as R's wilcox.test(x, y,
// paired = TRUE): zero differences are dropped; V = sum of the ranks of |d| over positive d.
// The p-value is exact for n < 50 non-zero differences when there are no ties and no zeros,
// else the normal approximation with tie and continuity correction. `z` is that normal
// approximation in either case and r = z / sqrt(n) the effect size (negative: x < y).
struct WilcoxonResult {
  int n = 0;      // non-zero differences
  int zeros = 0;  // dropped zero differences
  bool ties = false;
  bool exact = false;
  double v = 0;
  double z = 0;
  double p = 0;
  double r = 0;
};
StatusOr<WilcoxonResult> WilcoxonSignedRank(const std::vector<double>& x,
                                            const std::vector<double>& y);

// Raw NASA-TLX: the mean of the six subscales (mental, physical, temporal, performance, effort,
// frustration), each in [0, 100].
inline constexpr int kTlxSubscales = 6;
extern const char* const kTlxSubscaleNames[kTlxSubscales];
StatusOr<double> RawTlx(const std::array<double, kTlxSubscales>& subscales);

// System Usability Scale of ten answers 1-5 in the standard order:
// 2.5 x (sum over odd items of (x - 1) + sum over even items of (5 - x)), in [0, 100].
inline constexpr int kSusItems = 10;
StatusOr<double> SusScore(const std::array<int, kSusItems>& answers);

// ---- The report's rows of these tests (`study report`, study/report.h) ----------------------

// One test of one measure at one level (or "all"): NaN where a number does not apply; a test
// that cannot run keeps NaN and names its reason in `note`.
struct TestRow {
  static constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  std::string measure, level, test, statistic_name, effect_name, note;
  int n = 0;
  double statistic = kNaN, df1 = kNaN, df2 = kNaN, p = kNaN, effect = kNaN;
  double nocomm_mean = kNaN, withcomm_mean = kNaN, change_percent = kNaN;
};

// Values of the ids present in both conditions, in id order.
struct PairedValues {
  std::vector<double> nocomm, withcomm;
};

// H1 for one questionnaire score (level "all"): Shapiro-Wilk of the differences, Levene
// (mean- and median-centred) between conditions and the paired t-test, appended to *rows.
void QuestionnaireTests(const std::string& measure, const PairedValues& pairs,
                        std::vector<TestRow>* rows);
// H2 for one performance measure at one level: the paired Wilcoxon signed-rank test.
TestRow WilcoxonRow(const std::string& measure, const std::string& level,
                    const PairedValues& pairs);
// WilcoxonRow, unless every value of both conditions is the same up to 1e-3 of its size (a
// step's wall time in tick mode is the tick): then a "not_tested" row, "constant by construction".
TestRow PerformanceTestRow(const std::string& measure, const std::string& level, const PairedValues& pairs);

}  // namespace mixture::study
