// The study statistics against published values. Every reference number below was printed by
// R 4.2 (r-base-core, Debian 12) on the data in the test; where the data set is one of R's
// (datasets::sleep, PlantGrowth, ToothGrowth) or a textbook's, the comment says which, and the
// value agrees with the one found in R's documentation / the textbook.
#include "study/stats.h"

#include <cmath>
#include <vector>

#include <boost/math/distributions/normal.hpp>
#include <gtest/gtest.h>

namespace mixture::study {
namespace {

// R's datasets::sleep (Cushny & Peebles 1905, Student 1908): extra sleep of 10 patients with
// drug 1 (group 1) and drug 2 (group 2).
const std::vector<double> kSleep1 = {0.7, -1.6, -0.2, -1.2, -0.1, 3.4, 3.7, 0.8, 0.0, 2.0};
const std::vector<double> kSleep2 = {1.9, 0.8, 1.1, 0.1, -0.1, 4.4, 5.5, 1.6, 4.6, 3.4};

std::vector<double> Diff(const std::vector<double>& x, const std::vector<double>& y) {
  std::vector<double> d;
  for (size_t i = 0; i < x.size(); ++i) d.push_back(x[i] - y[i]);
  return d;
}

TEST(DescriptiveTest, MeanStdMedian) {
  EXPECT_DOUBLE_EQ(Mean({1, 2, 3, 4}), 2.5);
  EXPECT_NEAR(SampleStd({1, 2, 3, 4}), std::sqrt(5.0 / 3.0), 1e-15);
  EXPECT_DOUBLE_EQ(Median({3, 1, 2}), 2);
  EXPECT_DOUBLE_EQ(Median({4, 1, 3, 2}), 2.5);
  EXPECT_TRUE(std::isnan(Mean({})));
  EXPECT_TRUE(std::isnan(SampleStd({1})));
}

// t.test(extra[group == 1], extra[group == 2], paired = TRUE): t = -4.0621, df = 9,
// p-value = 0.002833, 95 % CI -2.4598858 -0.7001142, mean difference -1.58.
TEST(PairedTTestTest, SleepDataMatchesR) {
  auto r = PairedTTest(kSleep1, kSleep2);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->n, 10);
  EXPECT_NEAR(r->t, -4.0621277, 1e-6);
  EXPECT_DOUBLE_EQ(r->df, 9);
  EXPECT_NEAR(r->p, 0.00283289, 1e-8);
  EXPECT_NEAR(r->mean_diff, -1.58, 1e-12);
  EXPECT_NEAR(r->ci_low, -2.4598857633, 1e-9);
  EXPECT_NEAR(r->ci_high, -0.7001142367, 1e-9);
  // Cohen's d_z = t / sqrt(n).
  EXPECT_NEAR(r->cohen_dz, -4.0621277 / std::sqrt(10.0), 1e-6);
}

// A second pair (R: t = -4.9520883, df = 7, p-value = 0.001652336, CI -21.239068523
// -7.510931477, mean difference -14.375).
TEST(PairedTTestTest, SecondDataSetMatchesR) {
  auto r = PairedTTest({60, 45, 50, 70, 40, 55, 65, 35}, {75, 60, 55, 80, 70, 60, 85, 50});
  ASSERT_TRUE(r.ok());
  EXPECT_NEAR(r->t, -4.9520883, 1e-6);
  EXPECT_NEAR(r->p, 0.001652336, 1e-9);
  EXPECT_NEAR(r->ci_low, -21.239068523, 1e-8);
  EXPECT_NEAR(r->ci_high, -7.510931477, 1e-8);
}

TEST(PairedTTestTest, RefusesBadInput) {
  EXPECT_EQ(PairedTTest({1}, {2}).status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(PairedTTest({1, 2}, {2}).status().message().find("equal counts"), std::string::npos);
  EXPECT_NE(PairedTTest({1, NAN}, {2, 3}).status().message().find("NaN"), std::string::npos);
  EXPECT_NE(PairedTTest({1, 2, 3}, {2, 3, 4}).status().message().find("constant"),
            std::string::npos);
}

// wilcox.test(extra[group == 1], extra[group == 2], paired = TRUE): one zero difference
// (dropped) and ties, so the normal approximation with continuity correction: V = 0,
// p-value = 0.009091 (R: 0.009090698).
TEST(WilcoxonTest, SleepDataWithTiesAndZeroMatchesR) {
  auto r = WilcoxonSignedRank(kSleep1, kSleep2);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->n, 9);
  EXPECT_EQ(r->zeros, 1);
  EXPECT_TRUE(r->ties);
  EXPECT_FALSE(r->exact);
  EXPECT_DOUBLE_EQ(r->v, 0);
  EXPECT_NEAR(r->p, 0.009090698, 1e-9);
  // z = (0 - 22.5 + 0.5) / sqrt(71.25 - 6 / 48), r = z / 3.
  const double z = -22.0 / std::sqrt(71.125);
  EXPECT_NEAR(r->z, z, 1e-12);
  EXPECT_NEAR(r->r, z / 3, 1e-12);
}

// R's ?wilcox.test example (Hollander & Wolfe 1973, p. 29: depression scale of 9 patients at
// the first (x) and second (y) visit): exact test, V = 40, p-value = 0.03906 (= 0.0390625).
TEST(WilcoxonTest, HollanderWolfeExactMatchesR) {
  const std::vector<double> x = {1.83, 0.50, 1.62, 2.48, 1.68, 1.88, 1.55, 3.06, 1.30};
  const std::vector<double> y = {0.878, 0.647, 0.598, 2.05, 1.06, 1.29, 1.06, 3.14, 1.29};
  auto r = WilcoxonSignedRank(x, y);
  ASSERT_TRUE(r.ok());
  EXPECT_TRUE(r->exact);
  EXPECT_DOUBLE_EQ(r->v, 40);
  EXPECT_NEAR(r->p, 0.0390625, 1e-12);  // 2 x 10 / 512
}

// Exact, V below the centre: d = (1.5, -0.5, 2.5, 3.5, -4.5, 5.5, ..., -8.5, 9.5, 10.5, 11.5)
// against 0 (R: V = 63, p-value = 0.06396484).
TEST(WilcoxonTest, ExactTwelveMatchesR) {
  const std::vector<double> d = {1.5, -0.5, 2.5, 3.5, -4.5, 5.5, 6.5, 7.5, -8.5, 9.5, 10.5, 11.5};
  auto r = WilcoxonSignedRank(d, std::vector<double>(d.size(), 0.0));
  ASSERT_TRUE(r.ok());
  EXPECT_TRUE(r->exact);
  EXPECT_DOUBLE_EQ(r->v, 63);
  EXPECT_NEAR(r->p, 0.06396484, 1e-8);
}

// n = 60 >= 50 without ties: normal approximation with continuity correction.
// d_i = (37 i mod 101) - 40.25, i = 1..60 (R: V = 1266, p-value = 0.009873114).
TEST(WilcoxonTest, LargeSampleNormalApproximationMatchesR) {
  std::vector<double> d;
  for (int i = 1; i <= 60; ++i) d.push_back((37 * i) % 101 - 40.25);
  auto r = WilcoxonSignedRank(d, std::vector<double>(d.size(), 0.0));
  ASSERT_TRUE(r.ok());
  EXPECT_FALSE(r->exact);
  EXPECT_FALSE(r->ties);
  EXPECT_DOUBLE_EQ(r->v, 1266);
  EXPECT_NEAR(r->p, 0.009873114, 1e-9);
}

TEST(WilcoxonTest, RefusesAllZeroDifferences) {
  auto r = WilcoxonSignedRank({1, 2}, {1, 2});
  EXPECT_NE(r.status().message().find("every difference is zero"), std::string::npos);
}

// shapiro.test(extra[group == 1] - extra[group == 2]) on R's sleep: W = 0.82987, p = 0.03334.
TEST(ShapiroWilkTest, SleepDifferencesMatchR) {
  auto r = ShapiroWilk(Diff(kSleep1, kSleep2));
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_NEAR(r->w, 0.82987133, 1e-7);
  EXPECT_NEAR(r->p, 0.03334161, 1e-7);
}

// Shapiro & Wilk (1965), §4 example: weights of 11 men (lb), W = 0.79 (R: W = 0.78881469,
// p-value = 0.006703814).
TEST(ShapiroWilkTest, ShapiroWilk1965ExampleMatchesR) {
  auto r = ShapiroWilk({148, 154, 158, 160, 161, 162, 166, 170, 182, 195, 236});
  ASSERT_TRUE(r.ok());
  EXPECT_NEAR(r->w, 0.78881469, 1e-7);
  EXPECT_NEAR(r->p, 0.006703814, 1e-8);
}

// R's datasets::ToothGrowth$len (n = 60, Royston's n >= 12 branch): W = 0.96743, p = 0.1091.
TEST(ShapiroWilkTest, ToothGrowthMatchesR) {
  const std::vector<double> len = {
      4.2,  11.5, 7.3,  5.8,  6.4,  10,   11.2, 11.2, 5.2,  7,    16.5, 16.5, 15.2, 17.3, 22.5,
      17.3, 13.6, 14.5, 18.8, 15.5, 23.6, 18.5, 33.9, 25.5, 26.4, 32.5, 26.7, 21.5, 23.3, 29.5,
      15.2, 21.5, 17.6, 9.7,  14.5, 10,   8.2,  9.4,  16.5, 9.7,  19.7, 23.3, 23.6, 26.4, 20,
      25.2, 25.8, 21.2, 14.5, 27.3, 25.5, 26.4, 22.4, 24.5, 24.8, 30.9, 26.4, 27.3, 29.4, 23};
  auto r = ShapiroWilk(len);
  ASSERT_TRUE(r.ok());
  EXPECT_NEAR(r->w, 0.96742864, 1e-7);
  EXPECT_NEAR(r->p, 0.1091005, 1e-6);
}

// Small samples: n = 3 has an exact p (R: c(1, 2, 4): W = 0.96428571, p = 0.6368868; equally
// spaced: W = 1, p = 1); n = 5 (R: c(2.1, 3.5, 1, 7.9, 4.4): W = 0.94438007, p = 0.6970473).
TEST(ShapiroWilkTest, SmallSamplesMatchR) {
  auto r3 = ShapiroWilk({1, 2, 4});
  ASSERT_TRUE(r3.ok());
  EXPECT_NEAR(r3->w, 0.96428571, 1e-7);
  EXPECT_NEAR(r3->p, 0.6368868, 1e-6);
  auto even = ShapiroWilk({1, 2, 3});
  ASSERT_TRUE(even.ok());
  EXPECT_NEAR(even->w, 1.0, 1e-12);
  EXPECT_NEAR(even->p, 1.0, 1e-6);
  auto r5 = ShapiroWilk({2.1, 3.5, 1.0, 7.9, 4.4});
  ASSERT_TRUE(r5.ok());
  EXPECT_NEAR(r5->w, 0.94438007, 1e-7);
  EXPECT_NEAR(r5->p, 0.6970473, 1e-6);
}

// n = 200, x_i = 3 sin(i) + (i mod 7) (R: W = 0.98841395, p-value = 0.1039944); and the
// order is irrelevant.
TEST(ShapiroWilkTest, LargerSampleMatchesR) {
  std::vector<double> x;
  for (int i = 200; i >= 1; --i) x.push_back(3 * std::sin(i) + i % 7);
  auto r = ShapiroWilk(x);
  ASSERT_TRUE(r.ok());
  EXPECT_NEAR(r->w, 0.98841395, 1e-7);
  EXPECT_NEAR(r->p, 0.1039944, 1e-6);
}

// Normal quantiles (Blom scores) are as normal as a sample gets: W near 1 (R for n = 20:
// W = 0.99717969, p = 1), and p equals Royston's normal approximation of log(1 - W) computed
// here independently (n >= 12: mean -1.5861 - .31082 u - .083751 u^2 + .0038915 u^3,
// log sd -.4803 - .082676 u + .0030302 u^2, u = log n).
TEST(ShapiroWilkTest, NormalScoresNearOneAndRoystonTail) {
  for (int n : {20, 100, 1000}) {
    std::vector<double> x;
    boost::math::normal normal;
    for (int i = 1; i <= n; ++i) x.push_back(quantile(normal, (i - 0.375) / (n + 0.25)));
    auto r = ShapiroWilk(x);
    ASSERT_TRUE(r.ok());
    EXPECT_GT(r->w, 0.997);
    if (n == 20) {
      EXPECT_NEAR(r->w, 0.99717969, 1e-7);
    }
    const double u = std::log(n);
    const double m = -1.5861 - .31082 * u - .083751 * u * u + .0038915 * u * u * u;
    const double s = std::exp(-.4803 - .082676 * u + .0030302 * u * u);
    const double p = cdf(complement(normal, (std::log(1 - r->w) - m) / s));
    EXPECT_NEAR(r->p, p, 1e-9);
    EXPECT_GT(r->p, 0.99);
  }
}

TEST(ShapiroWilkTest, RefusesBadInput) {
  EXPECT_NE(ShapiroWilk({1, 2}).status().message().find("outside [3, 5000]"), std::string::npos);
  EXPECT_NE(ShapiroWilk(std::vector<double>(5001, 1.0)).status().message().find("5001"),
            std::string::npos);
  EXPECT_NE(ShapiroWilk({2, 2, 2}).status().message().find("identical"), std::string::npos);
  EXPECT_NE(ShapiroWilk({1, INFINITY, 3}).status().message().find("infinite"),
            std::string::npos);
}

// R's datasets::PlantGrowth (Dobson 1983): weight by group ctrl / trt1 / trt2.
// car::leveneTest(weight ~ group) (median-centred): F = 1.1192, Pr(>F) = 0.3412, Df 2, 27;
// the mean-centred Levene F by R's anova(lm(|y - group mean| ~ group)): F = 1.236963,
// p = 0.3061949.
TEST(LeveneTest, PlantGrowthMatchesR) {
  const std::vector<std::vector<double>> groups = {
      {4.17, 5.58, 5.18, 6.11, 4.50, 4.61, 5.17, 4.53, 5.33, 5.14},
      {4.81, 4.17, 4.41, 3.59, 5.87, 3.83, 6.03, 4.89, 4.32, 4.69},
      {6.31, 5.12, 5.54, 5.50, 5.37, 5.29, 4.92, 6.15, 5.80, 5.26}};
  auto median = Levene(groups, LeveneCenter::kMedian);
  ASSERT_TRUE(median.ok()) << median.status().ToString();
  EXPECT_EQ(median->df1, 2);
  EXPECT_EQ(median->df2, 27);
  EXPECT_NEAR(median->f, 1.1191856949, 1e-9);
  EXPECT_NEAR(median->p, 0.3412266241, 1e-9);
  auto mean = Levene(groups, LeveneCenter::kMean);
  ASSERT_TRUE(mean.ok());
  EXPECT_NEAR(mean->f, 1.236962954, 1e-8);
  EXPECT_NEAR(mean->p, 0.306194923, 1e-8);
}

TEST(LeveneTest, RefusesBadInput) {
  EXPECT_NE(Levene({{1, 2, 3}}, LeveneCenter::kMean).status().message().find("2 groups"),
            std::string::npos);
  EXPECT_NE(Levene({{1, 2}, {3}}, LeveneCenter::kMean).status().message().find("too few"),
            std::string::npos);
  EXPECT_NE(Levene({{1, 2}, {3, NAN}}, LeveneCenter::kMean).status().message().find("NaN"),
            std::string::npos);
}

// SUS (Brooke 1996): all answers 3 give 50; the best answers (5 on odd items, 1 on even
// items) 100, the worst 0; the docs/user-study.md example [4,2,4,1,5,2,4,2,4,2] gives
// 2.5 x (3+3+4+3+3 + 3+4+3+3+3) = 80.
TEST(QuestionnaireTest, SusScore) {
  EXPECT_DOUBLE_EQ(*SusScore({3, 3, 3, 3, 3, 3, 3, 3, 3, 3}), 50);
  EXPECT_DOUBLE_EQ(*SusScore({5, 1, 5, 1, 5, 1, 5, 1, 5, 1}), 100);
  EXPECT_DOUBLE_EQ(*SusScore({1, 5, 1, 5, 1, 5, 1, 5, 1, 5}), 0);
  EXPECT_DOUBLE_EQ(*SusScore({4, 2, 4, 1, 5, 2, 4, 2, 4, 2}), 80);
  auto bad = SusScore({3, 3, 3, 3, 3, 6, 3, 3, 3, 3});
  EXPECT_NE(bad.status().message().find("SUS item 6 is 6"), std::string::npos);
}

// Raw TLX (Hart 2006): the unweighted mean of the six subscales.
TEST(QuestionnaireTest, RawTlx) {
  EXPECT_DOUBLE_EQ(*RawTlx({35, 10, 40, 20, 30, 15}), 25);
  EXPECT_DOUBLE_EQ(*RawTlx({0, 0, 0, 0, 0, 0}), 0);
  auto bad = RawTlx({35, 10, 40, 103, 30, 15});
  EXPECT_NE(bad.status().message().find("performance is 103"), std::string::npos);
  EXPECT_FALSE(RawTlx({35, 10, NAN, 20, 30, 15}).ok());
}

}  // namespace
}  // namespace mixture::study
