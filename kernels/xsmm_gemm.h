// The small products through libxsmm's JIT kernels (libxsmm-dev), for comparison with SmallGemm:
// `MIXTURE_GEMM=xsmm` sends the products SmallGemm would take here instead (kernels/gemm.cc), and
// `mixture bench gemm` times both per shape. docs/benchmarks.md records which one the passes keep.
#pragma once

namespace mixture::kernels {

// Row-major C[m, n] = alpha * op(A) op(B) + beta * C, the arguments as kernels::Gemm's. libxsmm's
// kernels are column-major and take a transposed right operand only, so the row-major product
// runs as C^T = op(B)^T op(A)^T; a stored-transposed B (`tb`) is transposed into a per-thread
// buffer first. Returns false, computing nothing, where libxsmm has no kernel (alpha other than
// 1, beta other than 0 or 1, or no JIT for the CPU); the caller then uses the BLAS.
bool XsmmGemm(bool ta, bool tb, int m, int n, int k, float alpha, const float* a, int lda,
              const float* b, int ldb, float beta, float* c, int ldc);

}  // namespace mixture::kernels
