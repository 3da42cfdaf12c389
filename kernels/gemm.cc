#include "kernels/gemm.h"

#include <cblas.h>

#include <cstdlib>
#include <cstring>

#include "kernels/small_gemm.h"
#include "kernels/xsmm_gemm.h"

namespace mixture::kernels {

bool SmallProductsUseXsmm() {
  static const bool xsmm = [] {
    const char* env = std::getenv("MIXTURE_GEMM");
    return env != nullptr && std::strcmp(env, "xsmm") == 0;
  }();
  return xsmm;
}

void Gemm(bool ta, bool tb, int m, int n, int k, float alpha, const float* a, int lda,
          const float* b, int ldb, float beta, float* c, int ldc) {
  if (m == 0 || n == 0) return;
  if (k == 0) {  // C = beta * C; the BLAS would ask for leading dimensions of at least 1
    for (int i = 0; i < m; ++i) {
      for (int j = 0; j < n; ++j) c[i * ldc + j] = beta == 0.0f ? 0.0f : beta * c[i * ldc + j];
    }
    return;
  }
  if (SmallGemmPreferred(ta, tb, m, n, k)) {
    if (SmallProductsUseXsmm() && XsmmGemm(ta, tb, m, n, k, alpha, a, lda, b, ldb, beta, c, ldc)) return;
    SmallGemm(ta, tb, m, n, k, alpha, a, lda, b, ldb, beta, c, ldc);
    return;
  }
  cblas_sgemm(CblasRowMajor, ta ? CblasTrans : CblasNoTrans, tb ? CblasTrans : CblasNoTrans, m, n,
              k, alpha, a, lda, b, ldb, beta, c, ldc);
}

}  // namespace mixture::kernels
