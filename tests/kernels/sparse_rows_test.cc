// The sparse first-layer products against double-precision dense loops: widths below, at and
// between multiples of the 64-column chunk, empty rows and matrices, values other than 1,
// output and gradient row strides, rows built from other SparseRows.
#include "kernels/sparse_rows.h"

#include <gtest/gtest.h>

#include <random>
#include <vector>

namespace mixture::kernels {
namespace {

struct Case {
  int rows, cols, n;
};

TEST(SparseRowsTest, ProductsMatchDenseLoops) {
  std::mt19937 gen(3);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  for (const Case& cs : {Case{0, 5, 8}, Case{3, 1, 1}, Case{7, 77, 64}, Case{9, 13, 63},
                         Case{11, 40, 65}, Case{5, 815, 256}, Case{6, 24, 130}}) {
    const int R = cs.rows, K = cs.cols, n = cs.n, ldc = n + 3, ldd = n + 5;
    std::vector<float> a(static_cast<size_t>(R) * K, 0.0f), w(static_cast<size_t>(n) * K), bias(n),
        d(static_cast<size_t>(R) * ldd);
    for (float& x : w) x = u(gen);
    for (float& x : bias) x = u(gen);
    for (float& x : d) x = u(gen);
    for (int r = 0; r < R; ++r) {
      if (r == 1) continue;  // an empty row
      for (int k = 0; k < K; ++k) {
        const float p = u(gen);
        if (p > 0.7f) a[static_cast<size_t>(r) * K + k] = 1.0f;
        if (p < -0.8f) a[static_cast<size_t>(r) * K + k] = u(gen);
      }
    }
    SparseRows sp;
    sp.Clear(K);
    for (int r = 0; r < R; ++r) {
      sp.AppendDense(0, &a[static_cast<size_t>(r) * K], K);
      sp.EndRow();
    }
    ASSERT_EQ(sp.rows(), R);
    std::vector<float> c(static_cast<size_t>(R) * ldc, 7.0f), c0 = c, g(static_cast<size_t>(n) * K),
                                                              g0(g.size());
    for (float& x : g) x = u(gen);
    g0 = g;
    SparseTimesTransposed(sp, w.data(), n, bias.data(), c.data(), ldc);
    SparseTimesTransposed(sp, w.data(), n, nullptr, c0.data(), ldc);
    SparseWeightGradient(sp, d.data(), ldd, n, g.data());
    for (int r = 0; r < R; ++r) {
      for (int j = 0; j < n; ++j) {
        double want = 0.0;
        for (int k = 0; k < K; ++k)
          want += static_cast<double>(a[static_cast<size_t>(r) * K + k]) *
                  w[static_cast<size_t>(j) * K + k];
        EXPECT_NEAR(c0[static_cast<size_t>(r) * ldc + j], want, 1e-5 * (1 + K))
            << R << "x" << K << "x" << n;
        EXPECT_NEAR(c[static_cast<size_t>(r) * ldc + j], want + bias[j], 1e-5 * (1 + K));
      }
      for (int j = n; j < ldc; ++j)
        ASSERT_EQ(c[static_cast<size_t>(r) * ldc + j], 7.0f);  // stride kept
    }
    for (int j = 0; j < n; ++j) {
      for (int k = 0; k < K; ++k) {
        double want = g0[static_cast<size_t>(j) * K + k];
        for (int r = 0; r < R; ++r)
          want += static_cast<double>(a[static_cast<size_t>(r) * K + k]) *
                  d[static_cast<size_t>(r) * ldd + j];
        EXPECT_NEAR(g[static_cast<size_t>(j) * K + k], want, 1e-5 * (1 + R))
            << R << "x" << K << "x" << n;
      }
    }
  }
}

TEST(SparseRowsTest, RowsAssembledFromOthers) {
  SparseRows parts;
  parts.Clear(4);
  const float x[4] = {0.0f, 2.0f, 0.0f, -1.0f}, y[4] = {0.0f, 0.0f, 0.0f, 0.0f};
  parts.AppendDense(0, x, 4);
  parts.EndRow();
  parts.AppendDense(0, y, 4);
  parts.EndRow();
  EXPECT_EQ(parts.entries(), 2);
  EXPECT_DOUBLE_EQ(parts.Density(), 2.0 / 8.0);
  SparseRows joined;
  joined.Clear(9);
  joined.AppendRowOf(parts, 0, 0);
  joined.Append(4, 1.0f);
  joined.AppendRowOf(parts, 1, 5);
  joined.AppendRowOf(parts, 0, 5);
  joined.EndRow();
  ASSERT_EQ(joined.rows(), 1);
  ASSERT_EQ(joined.entries(), 5);
  const std::vector<int> cols(joined.col(), joined.col() + 5);
  EXPECT_EQ(cols, (std::vector<int>{1, 3, 4, 6, 8}));
  EXPECT_EQ(joined.val()[4], -1.0f);
}

}  // namespace
}  // namespace mixture::kernels
