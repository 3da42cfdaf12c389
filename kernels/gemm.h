// The one entry point for every float matrix product of the hand-written passes.
#pragma once

namespace mixture::kernels {

// Row-major C[m, n] = alpha * op(A) op(B) + beta * C with op(A) [m, k], op(B) [k, n]; `ta` /
// `tb`: A is stored [k, m] / B is stored [n, k]. beta 0 ignores C's contents. Small products
// go to SmallGemm (kernels/small_gemm.h) where the CPU has AVX2 + FMA, the rest to OpenBLAS's
// cblas_sgemm (linked; the same library LibTorch loads as libblas.so.3).
void Gemm(bool ta, bool tb, int m, int n, int k, float alpha, const float* a, int lda,
          const float* b, int ldb, float beta, float* c, int ldc);

}  // namespace mixture::kernels
