#include "kernels/xsmm_gemm.h"

#include <libxsmm.h>

#include <vector>

namespace mixture::kernels {

bool XsmmGemm(bool ta, bool tb, int m, int n, int k, float alpha, const float* a, int lda,
              const float* b, int ldb, float beta, float* c, int ldc) {
  if (alpha != 1.0f || (beta != 0.0f && beta != 1.0f)) return false;
  // The stored [n, k] B becomes [k, n] (column-major: B^T of n x k is an n-row matrix with
  // leading dimension n), so that the column-major kernel reads it untransposed.
  thread_local std::vector<float> transposed;
  if (tb) {
    transposed.resize(static_cast<size_t>(n) * k);
    libxsmm_otrans(transposed.data(), b, sizeof(float), k, n, ldb, n);
    b = transposed.data();
    ldb = n;
  }
  // Column-major C^T [n x m] = B' [n x k] * op(A)^T [k x m]; A stored [m, k] row-major is the
  // column-major [k x m] matrix already; a stored-transposed A ([k, m]) needs TRANS_B.
  const libxsmm_blasint mm = n, nn = m, kk = k, lda_x = ldb, ldb_x = lda, ldc_x = ldc;
  const int flags = (ta ? LIBXSMM_GEMM_FLAG_TRANS_B : 0) | (beta == 0.0f ? LIBXSMM_GEMM_FLAG_BETA_0 : 0);
  const libxsmm_smmfunction kernel =
      libxsmm_smmdispatch(mm, nn, kk, &lda_x, &ldb_x, &ldc_x, &alpha, &beta, &flags, nullptr);
  if (kernel == nullptr) return false;
  kernel(b, a, c);
  return true;
}

}  // namespace mixture::kernels
