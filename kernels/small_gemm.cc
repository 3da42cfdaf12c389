#include "kernels/small_gemm.h"

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "common/logging.h"

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#define MIXTURE_SMALL_GEMM_X86 1
#define MIXTURE_AVX2_FMA __attribute__((target("avx2,fma")))
#endif

namespace mixture::kernels {
namespace {

void TransposePlain(int n, int k, const float* b, int ldb, float* out, int ldo) {
  for (int j = 0; j < n; ++j) {
    for (int p = 0; p < k; ++p) out[static_cast<int64_t>(p) * ldo + j] = b[static_cast<int64_t>(j) * ldb + p];
  }
}

}  // namespace

#if MIXTURE_SMALL_GEMM_X86
namespace {

// The first `count` (0..8) of 8 lanes.
MIXTURE_AVX2_FMA inline __m256i LaneMask(int count) {
  return _mm256_cmpgt_epi32(_mm256_set1_epi32(count), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
}

// One block of C: MR rows by `cols` (1..16) columns. A(r, p) is a[r * lda + p], or a[p * lda
// + r] with TA; B(p, j) is bp[p * ldb + j], readable over 8 (cols <= 8) or 16 columns.
template <int MR, bool TA>
MIXTURE_AVX2_FMA void Block(int k, const float* a, int lda, const float* bp, int ldb, int cols, float alpha,
                            float beta, float* c, int ldc) {
  __m256 acc0[MR], acc1[MR];
  for (int r = 0; r < MR; ++r) acc0[r] = acc1[r] = _mm256_setzero_ps();
  if (cols > 8) {
    for (int p = 0; p < k; ++p) {
      const __m256 b0 = _mm256_loadu_ps(bp + static_cast<int64_t>(p) * ldb);
      const __m256 b1 = _mm256_loadu_ps(bp + static_cast<int64_t>(p) * ldb + 8);
      for (int r = 0; r < MR; ++r) {
        const __m256 ar = _mm256_broadcast_ss(TA ? a + static_cast<int64_t>(p) * lda + r : a + static_cast<int64_t>(r) * lda + p);
        acc0[r] = _mm256_fmadd_ps(ar, b0, acc0[r]);
        acc1[r] = _mm256_fmadd_ps(ar, b1, acc1[r]);
      }
    }
  } else {
    for (int p = 0; p < k; ++p) {
      const __m256 b0 = _mm256_loadu_ps(bp + static_cast<int64_t>(p) * ldb);
      for (int r = 0; r < MR; ++r) {
        const __m256 ar = _mm256_broadcast_ss(TA ? a + static_cast<int64_t>(p) * lda + r : a + static_cast<int64_t>(r) * lda + p);
        acc0[r] = _mm256_fmadd_ps(ar, b0, acc0[r]);
      }
    }
  }
  const __m256 va = _mm256_set1_ps(alpha), vb = _mm256_set1_ps(beta);
  for (int half = 0; half < 2; ++half) {
    const int lanes = std::min(8, cols - 8 * half);
    if (lanes <= 0) break;
    const __m256i mask = LaneMask(lanes);
    for (int r = 0; r < MR; ++r) {
      float* cr = c + static_cast<int64_t>(r) * ldc + 8 * half;
      __m256 x = _mm256_mul_ps(va, half == 0 ? acc0[r] : acc1[r]);
      if (beta != 0.0f) {
        const __m256 old = lanes == 8 ? _mm256_loadu_ps(cr) : _mm256_maskload_ps(cr, mask);
        x = _mm256_fmadd_ps(vb, old, x);
      }
      if (lanes == 8) {
        _mm256_storeu_ps(cr, x);
      } else {
        _mm256_maskstore_ps(cr, mask, x);
      }
    }
  }
}

template <bool TA>
MIXTURE_AVX2_FMA void Product(int m, int n, int k, float alpha, const float* a, int lda, const float* bp, int ldb,
                              float beta, float* c, int ldc) {
  // Column blocks outside, so a block's k x 16 panel of B stays in L1 while A streams past.
  for (int j = 0; j < n; j += 16) {
    const int cols = std::min(16, n - j);
    int i = 0;
    for (; i + 4 <= m; i += 4) {
      const float* ai = TA ? a + i : a + static_cast<int64_t>(i) * lda;
      Block<4, TA>(k, ai, lda, bp + j, ldb, cols, alpha, beta, c + static_cast<int64_t>(i) * ldc + j, ldc);
    }
    const float* ai = TA ? a + i : a + static_cast<int64_t>(i) * lda;
    float* ci = c + static_cast<int64_t>(i) * ldc + j;
    switch (m - i) {
      case 3: Block<3, TA>(k, ai, lda, bp + j, ldb, cols, alpha, beta, ci, ldc); break;
      case 2: Block<2, TA>(k, ai, lda, bp + j, ldb, cols, alpha, beta, ci, ldc); break;
      case 1: Block<1, TA>(k, ai, lda, bp + j, ldb, cols, alpha, beta, ci, ldc); break;
      default: break;
    }
  }
}

// C = alpha A B^T + beta C with A [m, k] and B [n, k] both read along k (no packing): blocks
// of 2 rows of A by 4 rows of B, eight 8-lane dot products reduced at the end. Past m or n the
// last row is used again and its results not stored.
MIXTURE_AVX2_FMA void DotBlock(int k, const float* const a[2], const float* const b[4], __m256i tail, float alpha,
                               float beta, float* const c[2], int cols) {
  __m256 acc[8];
  for (__m256& x : acc) x = _mm256_setzero_ps();
  const int k8 = k & ~7;
  for (int p = 0; p < k8; p += 8) {
    const __m256 x0 = _mm256_loadu_ps(a[0] + p), x1 = _mm256_loadu_ps(a[1] + p);
    for (int j = 0; j < 4; ++j) {
      const __m256 y = _mm256_loadu_ps(b[j] + p);
      acc[j] = _mm256_fmadd_ps(x0, y, acc[j]);
      acc[4 + j] = _mm256_fmadd_ps(x1, y, acc[4 + j]);
    }
  }
  if (k8 < k) {  // masked lanes load as zero
    const __m256 x0 = _mm256_maskload_ps(a[0] + k8, tail), x1 = _mm256_maskload_ps(a[1] + k8, tail);
    for (int j = 0; j < 4; ++j) {
      const __m256 y = _mm256_maskload_ps(b[j] + k8, tail);
      acc[j] = _mm256_fmadd_ps(x0, y, acc[j]);
      acc[4 + j] = _mm256_fmadd_ps(x1, y, acc[4 + j]);
    }
  }
  for (int r = 0; r < 2; ++r) {
    if (c[r] == nullptr) continue;
    // hadd(hadd(a0, a1), hadd(a2, a3)) = the four sums split over the two 128-bit halves.
    const __m256 q = _mm256_hadd_ps(_mm256_hadd_ps(acc[4 * r], acc[4 * r + 1]), _mm256_hadd_ps(acc[4 * r + 2], acc[4 * r + 3]));
    __m128 x = _mm_mul_ps(_mm_set1_ps(alpha), _mm_add_ps(_mm256_castps256_ps128(q), _mm256_extractf128_ps(q, 1)));
    if (cols == 4) {
      if (beta != 0.0f) x = _mm_fmadd_ps(_mm_set1_ps(beta), _mm_loadu_ps(c[r]), x);
      _mm_storeu_ps(c[r], x);
      continue;
    }
    float out[4];
    _mm_storeu_ps(out, x);
    for (int j = 0; j < cols; ++j) c[r][j] = out[j] + (beta != 0.0f ? beta * c[r][j] : 0.0f);
  }
}

MIXTURE_AVX2_FMA void DotProduct(int m, int n, int k, float alpha, const float* a, int lda, const float* b, int ldb,
                                 float beta, float* c, int ldc) {
  const __m256i tail = LaneMask(k & 7);
  for (int j = 0; j < n; j += 4) {
    const int cols = std::min(4, n - j);
    const float* bj[4];
    for (int q = 0; q < 4; ++q) bj[q] = b + static_cast<int64_t>(std::min(j + q, n - 1)) * ldb;
    for (int i = 0; i < m; i += 2) {
      const int i1 = std::min(i + 1, m - 1);
      const float* ai[2] = {a + static_cast<int64_t>(i) * lda, a + static_cast<int64_t>(i1) * lda};
      float* const ci[2] = {c + static_cast<int64_t>(i) * ldc + j, i1 > i ? c + static_cast<int64_t>(i1) * ldc + j : nullptr};
      DotBlock(k, ai, bj, tail, alpha, beta, ci, cols);
    }
  }
}

// out[p * ldo + j] = b[j * ldb + p] for an 8 x 8 block.
MIXTURE_AVX2_FMA void Transpose8x8(const float* b, int ldb, float* out, int ldo) {
  __m256 r[8], t[8];
  for (int q = 0; q < 8; ++q) r[q] = _mm256_loadu_ps(b + static_cast<int64_t>(q) * ldb);
  for (int q = 0; q < 8; q += 2) {
    t[q] = _mm256_unpacklo_ps(r[q], r[q + 1]);
    t[q + 1] = _mm256_unpackhi_ps(r[q], r[q + 1]);
  }
  for (int q = 0; q < 8; q += 4) {
    r[q] = _mm256_shuffle_ps(t[q], t[q + 2], _MM_SHUFFLE(1, 0, 1, 0));
    r[q + 1] = _mm256_shuffle_ps(t[q], t[q + 2], _MM_SHUFFLE(3, 2, 3, 2));
    r[q + 2] = _mm256_shuffle_ps(t[q + 1], t[q + 3], _MM_SHUFFLE(1, 0, 1, 0));
    r[q + 3] = _mm256_shuffle_ps(t[q + 1], t[q + 3], _MM_SHUFFLE(3, 2, 3, 2));
  }
  for (int q = 0; q < 4; ++q) {
    _mm256_storeu_ps(out + static_cast<int64_t>(q) * ldo, _mm256_permute2f128_ps(r[q], r[q + 4], 0x20));
    _mm256_storeu_ps(out + static_cast<int64_t>(q + 4) * ldo, _mm256_permute2f128_ps(r[q], r[q + 4], 0x31));
  }
}

MIXTURE_AVX2_FMA void TransposeAvx2(int n, int k, const float* b, int ldb, float* out, int ldo) {
  const int n8 = n & ~7, k8 = k & ~7;
  for (int j = 0; j < n8; j += 8) {
    for (int p = 0; p < k8; p += 8) {
      Transpose8x8(b + static_cast<int64_t>(j) * ldb + p, ldb, out + static_cast<int64_t>(p) * ldo + j, ldo);
    }
  }
  for (int j = 0; j < n; ++j) {  // the tails: rows past n8, columns past k8
    const float* bj = b + static_cast<int64_t>(j) * ldb;
    for (int p = j < n8 ? k8 : 0; p < k; ++p) out[static_cast<int64_t>(p) * ldo + j] = bj[p];
  }
}

// op(B) as [k, ldp] rows (ldp = n rounded up to 8, the padding zero).
const float* PackB(bool tb, int n, int k, const float* b, int ldb, int* ldp) {
  thread_local std::vector<float> pack;
  const int w = (n + 7) & ~7;
  pack.resize(static_cast<size_t>(k) * w);
  for (int p = 0; p < k && w > n; ++p) std::memset(&pack[static_cast<size_t>(p) * w + n], 0, sizeof(float) * (w - n));
  if (tb) {
    TransposeAvx2(n, k, b, ldb, pack.data(), w);
  } else {
    for (int p = 0; p < k; ++p) std::memcpy(&pack[static_cast<size_t>(p) * w], b + static_cast<int64_t>(p) * ldb, sizeof(float) * n);
  }
  *ldp = w;
  return pack.data();
}

bool CpuHasAvx2Fma() {
  static const bool has = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return has;
}

}  // namespace

bool SmallGemmEnabled() {
  static const bool enabled = [] {
    const char* env = std::getenv("MIXTURE_SMALL_GEMM");
    return CpuHasAvx2Fma() && !(env != nullptr && std::strcmp(env, "0") == 0);
  }();
  return enabled;
}

void SmallGemm(bool ta, bool tb, int m, int n, int k, float alpha, const float* a, int lda, const float* b,
               int ldb, float beta, float* c, int ldc) {
  MIXTURE_CHECK(m >= 0 && n >= 0 && k >= 0);
  if (m == 0 || n == 0) return;
  if (k == 0) {
    for (int i = 0; i < m; ++i) {
      float* ci = c + static_cast<int64_t>(i) * ldc;
      for (int j = 0; j < n; ++j) ci[j] = beta == 0.0f ? 0.0f : beta * ci[j];
    }
    return;
  }
  if (!ta && tb && m < kSmallGemmDotRows) {
    DotProduct(m, n, k, alpha, a, lda, b, ldb, beta, c, ldc);
    return;
  }
  int ldp = ldb;
  const float* bp = b;
  // B is read in place when its rows are [k, n] with whole 8-lane blocks.
  if (tb || n % 8 != 0) bp = PackB(tb, n, k, b, ldb, &ldp);
  if (ta) {
    Product<true>(m, n, k, alpha, a, lda, bp, ldp, beta, c, ldc);
  } else {
    Product<false>(m, n, k, alpha, a, lda, bp, ldp, beta, c, ldc);
  }
}

void Transpose(int n, int k, const float* b, int ldb, float* out, int ldo) {
  if (CpuHasAvx2Fma()) {  // the CPU alone decides (MIXTURE_SMALL_GEMM only picks the products' path)
    TransposeAvx2(n, k, b, ldb, out, ldo);
  } else {
    TransposePlain(n, k, b, ldb, out, ldo);
  }
}

#else  // not x86-64 with GCC / Clang: never enabled

void Transpose(int n, int k, const float* b, int ldb, float* out, int ldo) { TransposePlain(n, k, b, ldb, out, ldo); }

bool SmallGemmEnabled() { return false; }

void SmallGemm(bool, bool, int, int, int, float, const float*, int, const float*, int, float, float*, int) {
  MIXTURE_CHECK(false && "SmallGemm needs x86-64 with AVX2 and FMA");
}

#endif

}  // namespace mixture::kernels
