// The one entry point for every float matrix product of the hand-written passes.
#pragma once

namespace mixture::kernels {

// Row-major C[m, n] = alpha * op(A) op(B) + beta * C with op(A) [m, k], op(B) [k, n]; `ta` /
// `tb`: A is stored [k, m] / B is stored [n, k]. beta 0 ignores C's contents. Small products
// go to SmallGemm (kernels/small_gemm.h) where the CPU has AVX2 + FMA, the rest to OpenBLAS's
// cblas_sgemm (linked; the same library LibTorch loads as libblas.so.3). With MIXTURE_GEMM=xsmm
// the small products go to libxsmm instead (kernels/xsmm_gemm.h), for comparison.
// Whether MIXTURE_GEMM=xsmm sends the small products to libxsmm (read once).
bool SmallProductsUseXsmm();

void Gemm(bool ta, bool tb, int m, int n, int k, float alpha, const float* a, int lda,
          const float* b, int ldb, float beta, float* c, int ldc);

}  // namespace mixture::kernels
