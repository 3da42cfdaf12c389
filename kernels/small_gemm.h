// A single-threaded AVX2 + FMA matrix product for the small products of the fused passes (at
// the easy sizes a PPO minibatch is a few dozen products of at most a few hundred rows by 64 to
// 192 columns). At these sizes a BLAS call is dominated by its fixed costs (argument checks,
// buffer set-up, packing both operands). This kernel packs nothing for A B^T (dot products of
// rows, 2 x 4 of them at a time) nor for A B / A^T B whose width is a multiple of 8 (a 4 x 16
// block of C in registers, B's rows read in place); other widths copy B's rows once. Built for
// AVX2 + FMA in its own translation unit (function attributes, not -march, so no inline
// function of another header is compiled for AVX2) and used only when the CPU has both;
// fused_kernels::Gemm falls back to the BLAS otherwise and for large products.
#pragma once

#include <cstdint>

namespace mixture::kernels {

// Whether SmallGemm can run here: the CPU has AVX2 and FMA and MIXTURE_SMALL_GEMM is not "0"
// (the switch lets a benchmark compare both paths in one binary). Read once.
bool SmallGemmEnabled();

// Products up to this many multiply-adds (m * n * k) go to SmallGemm when it is enabled ...
inline constexpr int64_t kSmallGemmMaxWork = int64_t{1} << 21;
// A B^T of fewer rows than this takes dot products of rows; of more, B is transposed first
// (n x k elements at every call, which only pays while B stays in the L2 cache: above
// kSmallGemmMaxPacked elements such products go to the BLAS).
inline constexpr int kSmallGemmDotRows = 8;
inline constexpr int64_t kSmallGemmMaxPacked = int64_t{1} << 15;

// Whether fused_kernels::Gemm sends this product to SmallGemm (enabled, and the limits above).
inline bool SmallGemmPreferred(bool ta, bool tb, int m, int n, int k) {
  const int64_t nk = static_cast<int64_t>(n) * k;
  if (nk * m > kSmallGemmMaxWork) return false;
  if (!ta && tb && m >= kSmallGemmDotRows && nk > kSmallGemmMaxPacked) return false;
  return SmallGemmEnabled();
}

// Row-major C[m, n] = alpha * op(A) op(B) + beta * C, op(A) [m, k], op(B) [k, n]; `ta` / `tb`:
// A is stored [k, m] / B is stored [n, k]; beta 0 ignores C's contents (as BLAS). Requires
// SmallGemmEnabled(), m, n, k >= 0.
void SmallGemm(bool ta, bool tb, int m, int n, int k, float alpha, const float* a, int lda,
               const float* b, int ldb, float beta, float* c, int ldc);

// out[p * ldo + j] = b[j * ldb + p] for B [n, k]: out = B^T as [k, n] rows (8 x 8 AVX2 blocks
// where the CPU has AVX2 + FMA, else a plain loop).
void Transpose(int n, int k, const float* b, int ldb, float* out, int ldo);

}  // namespace mixture::kernels
