// SmallGemm against a double-precision reference for every transposition, the tails of rows
// (m % 4) and columns (n % 16, n % 8), strides wider than the matrices, alpha / beta, and
// beta 0 over a C full of NaN (which must not leak in, as with BLAS).
#include "kernels/small_gemm.h"
#include "kernels/xsmm_gemm.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

namespace mixture::learner {
namespace {

struct Case {
  bool ta, tb;
  int m, n, k;
  float alpha, beta;
};

// Fills a stored [rows, cols] matrix with leading dimension ld >= cols.
std::vector<float> Random(int rows, int ld, std::mt19937& gen) {
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::vector<float> x(static_cast<size_t>(rows) * ld);
  for (float& v : x) v = u(gen);
  return x;
}

// `xsmm`: the product through libxsmm (kernels/xsmm_gemm.h) instead of SmallGemm.
void Check(const Case& cs, std::mt19937& gen, bool xsmm = false) {
  const int pad = 3;  // leading dimensions wider than the matrices
  const int a_rows = cs.ta ? cs.k : cs.m, a_cols = cs.ta ? cs.m : cs.k;
  const int b_rows = cs.tb ? cs.n : cs.k, b_cols = cs.tb ? cs.k : cs.n;
  const int lda = a_cols + pad, ldb = b_cols + pad, ldc = cs.n + pad;
  const std::vector<float> a = Random(a_rows, lda, gen), b = Random(b_rows, ldb, gen);
  std::vector<float> c = Random(cs.m, ldc, gen);
  if (cs.beta == 0.0f) {
    for (int i = 0; i < cs.m; ++i) {
      for (int j = 0; j < cs.n; ++j) c[static_cast<size_t>(i) * ldc + j] = std::numeric_limits<float>::quiet_NaN();
    }
  }
  const std::vector<float> c0 = c;
  if (xsmm) {
    ASSERT_TRUE(kernels::XsmmGemm(cs.ta, cs.tb, cs.m, cs.n, cs.k, cs.alpha, a.data(), lda, b.data(), ldb, cs.beta,
                                  c.data(), ldc))
        << "libxsmm has no kernel for ta " << cs.ta << " tb " << cs.tb << " m " << cs.m << " n " << cs.n;
  } else {
    kernels::SmallGemm(cs.ta, cs.tb, cs.m, cs.n, cs.k, cs.alpha, a.data(), lda, b.data(), ldb, cs.beta, c.data(), ldc);
  }
  for (int i = 0; i < cs.m; ++i) {
    for (int j = 0; j < ldc; ++j) {
      const size_t at = static_cast<size_t>(i) * ldc + j;
      if (j >= cs.n) {  // the stride's padding is never written
        ASSERT_EQ(c[at], c0[at]) << "padding written at row " << i << " col " << j;
        continue;
      }
      double sum = 0.0;
      for (int p = 0; p < cs.k; ++p) {
        const double x = cs.ta ? a[static_cast<size_t>(p) * lda + i] : a[static_cast<size_t>(i) * lda + p];
        const double y = cs.tb ? b[static_cast<size_t>(j) * ldb + p] : b[static_cast<size_t>(p) * ldb + j];
        sum += x * y;
      }
      const double want = cs.alpha * sum + (cs.beta == 0.0f ? 0.0 : cs.beta * static_cast<double>(c0[at]));
      ASSERT_NEAR(c[at], want, 1e-5 * (1.0 + std::abs(want)) * std::sqrt(cs.k + 1.0))
          << "ta " << cs.ta << " tb " << cs.tb << " m " << cs.m << " n " << cs.n << " k " << cs.k << " at (" << i
          << ", " << j << ")";
    }
  }
}

TEST(SmallGemmTest, MatchesReferenceForEveryLayoutAndTail) {
  if (!kernels::SmallGemmEnabled()) GTEST_SKIP() << "no AVX2 + FMA on this CPU (or MIXTURE_SMALL_GEMM=0)";
  std::mt19937 gen(7);
  const int sizes_m[] = {1, 2, 3, 4, 5, 7, 8, 33};
  const int sizes_n[] = {1, 5, 8, 9, 16, 17, 24, 63, 64, 192};
  const int sizes_k[] = {1, 3, 8, 64};
  int cases = 0;
  for (bool ta : {false, true}) {
    for (bool tb : {false, true}) {
      for (int m : sizes_m) {
        for (int n : sizes_n) {
          for (int k : sizes_k) {
            const float beta = (m + n + k) % 3 == 0 ? 0.0f : ((m + n) % 2 == 0 ? 1.0f : -0.5f);
            Check({ta, tb, m, n, k, (n % 2 == 0) ? 1.0f : 0.75f, beta}, gen);
            ++cases;
          }
        }
      }
    }
  }
  EXPECT_EQ(cases, 2 * 2 * 8 * 10 * 4);
}

// The comparison path (MIXTURE_GEMM=xsmm): the same products through libxsmm, for the alpha 1 and
// beta 0 / 1 the fused passes use; other alpha / beta are declined so that the BLAS runs them.
TEST(XsmmGemmTest, MatchesReferenceForEveryLayoutAndDeclinesOtherScales) {
  if (!kernels::SmallGemmEnabled()) GTEST_SKIP() << "no AVX2 + FMA on this CPU (or MIXTURE_SMALL_GEMM=0)";
  std::mt19937 gen(11);
  for (bool ta : {false, true}) {
    for (bool tb : {false, true}) {
      for (int m : {1, 3, 8, 33}) {
        for (int n : {1, 9, 64, 192}) {
          for (int k : {1, 8, 64}) Check({ta, tb, m, n, k, 1.0f, (m + n + k) % 2 == 0 ? 0.0f : 1.0f}, gen, true);
        }
      }
    }
  }
  std::vector<float> a(4, 1.0f), b(4, 1.0f), c(4, 0.0f);
  EXPECT_FALSE(kernels::XsmmGemm(false, false, 2, 2, 2, 0.5f, a.data(), 2, b.data(), 2, 0.0f, c.data(), 2));
  EXPECT_FALSE(kernels::XsmmGemm(false, false, 2, 2, 2, 1.0f, a.data(), 2, b.data(), 2, -0.5f, c.data(), 2));
  EXPECT_EQ(c, std::vector<float>(4, 0.0f)) << "a declined product wrote C";
}

TEST(SmallGemmTest, ZeroDepthScalesCByBeta) {
  if (!kernels::SmallGemmEnabled()) GTEST_SKIP() << "no AVX2 + FMA on this CPU (or MIXTURE_SMALL_GEMM=0)";
  std::vector<float> c = {1.0f, 2.0f, 3.0f, 4.0f};
  kernels::SmallGemm(false, false, 2, 2, 0, 1.0f, nullptr, 1, nullptr, 2, 0.5f, c.data(), 2);
  EXPECT_EQ(c, (std::vector<float>{0.5f, 1.0f, 1.5f, 2.0f}));
  kernels::SmallGemm(false, false, 2, 2, 0, 1.0f, nullptr, 1, nullptr, 2, 0.0f, c.data(), 2);
  EXPECT_EQ(c, (std::vector<float>{0.0f, 0.0f, 0.0f, 0.0f}));
}

TEST(SmallGemmTest, TransposeMatchesElementwise) {
  std::mt19937 gen(3);
  for (int n : {1, 7, 8, 9, 16, 63, 192}) {
    for (int k : {1, 5, 8, 24, 64}) {
      const int ldb = k + 2, ldo = n + 5;
      const std::vector<float> b = Random(n, ldb, gen);
      std::vector<float> out(static_cast<size_t>(k) * ldo, -7.0f);
      kernels::Transpose(n, k, b.data(), ldb, out.data(), ldo);
      for (int p = 0; p < k; ++p) {
        for (int j = 0; j < ldo; ++j) {
          const float want = j < n ? b[static_cast<size_t>(j) * ldb + p] : -7.0f;
          ASSERT_EQ(out[static_cast<size_t>(p) * ldo + j], want) << "n " << n << " k " << k << " at " << p << ", " << j;
        }
      }
    }
  }
}

}  // namespace
}  // namespace mixture::learner
