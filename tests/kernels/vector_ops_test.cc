// The attention passes' vector loops against plain double-precision loops, for lengths below,
// at and between multiples of the 16 partial sums.
#include "kernels/vector_ops.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <utility>
#include <vector>

namespace mixture::learner {
namespace {

TEST(VectorOpsTest, MatchPlainLoops) {
  std::mt19937 gen(9);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  for (int d : {0, 1, 7, 15, 16, 17, 31, 32, 33, 128, 131}) {
    std::vector<float> a(d), b(d), y(d), dq(d), dk(d);
    for (auto* v : {&a, &b, &y, &dq, &dk}) {
      for (float& x : *v) x = u(gen);
    }
    double dot = 0.0;
    for (int x = 0; x < d; ++x) dot += static_cast<double>(a[x]) * b[x];
    const double tol = 1e-6 * (1.0 + d);
    EXPECT_NEAR(kernels::Dot(d, a.data(), b.data()), dot, tol) << "d " << d;

    std::vector<float> y1 = y;
    kernels::Axpy(d, 0.5f, a.data(), y1.data());
    for (int x = 0; x < d; ++x) ASSERT_FLOAT_EQ(y1[x], y[x] + 0.5f * a[x]) << "d " << d;

    std::vector<float> dv = y;
    EXPECT_NEAR(kernels::DotAxpy(d, a.data(), b.data(), -0.25f, dv.data()), dot, tol) << "d " << d;
    for (int x = 0; x < d; ++x) ASSERT_FLOAT_EQ(dv[x], y[x] - 0.25f * a[x]) << "d " << d;

    std::vector<float> dq1 = dq, dk1 = dk;
    kernels::Axpy2(d, 2.0f, a.data(), b.data(), dq1.data(), dk1.data());
    for (int x = 0; x < d; ++x) {
      ASSERT_FLOAT_EQ(dq1[x], dq[x] + 2.0f * a[x]) << "d " << d;
      ASSERT_FLOAT_EQ(dk1[x], dk[x] + 2.0f * b[x]) << "d " << d;
    }
  }
}

// The bias gradients' column sums: every row in order, a row stride wider than the columns.
TEST(VectorOpsTest, ColumnSumsMatchPlainLoops) {
  std::mt19937 gen(4);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  for (const auto& [rows, cols] : std::vector<std::pair<int, int>>{{0, 5}, {1, 1}, {7, 17}, {300, 768}}) {
    const int ld = cols + 3;
    std::vector<float> d(static_cast<size_t>(rows) * ld), sums(cols, 9.0f), out(cols);
    for (float& x : d) x = u(gen);
    for (float& x : out) x = u(gen);
    const std::vector<float> before = out;
    kernels::ColumnSums(rows, cols, d.data(), ld, sums.data());
    kernels::AddColumnSums(rows, cols, d.data(), ld, out.data());
    for (int c = 0; c < cols; ++c) {
      float want = 0.0f;
      for (int r = 0; r < rows; ++r) want += d[static_cast<size_t>(r) * ld + c];
      ASSERT_EQ(sums[c], want) << rows << " x " << cols << " column " << c;  // the same order
      ASSERT_EQ(out[c], before[c] + want);
    }
  }
}

}  // namespace
}  // namespace mixture::learner
