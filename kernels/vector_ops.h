// Short vector loops of the attention passes (learner/fused_ppo_attention.cc,
// fused_kernels::CommForwardPass): a head's dot products and updates over d = H / heads floats;
// and the bias gradients' column sums.
// Written so the compiler vectorises them, the dot product with 16 partial sums (a float sum
// in one order does not vectorise), and built for AVX2 + FMA as well as the baseline (picked
// by the CPU at load time). No LibTorch or Eigen here.
#pragma once

namespace mixture::kernels {

// sum_x a[x] b[x].
float Dot(int d, const float* a, const float* b);
// y[x] += alpha * x[x].
void Axpy(int d, float alpha, const float* x, float* y);
// Returns sum_x dm[x] v[x] and adds w * dm[x] to dv[x] (one pass over dm: the attention
// backward's value step).
float DotAxpy(int d, const float* dm, const float* v, float w, float* dv);
// dq[x] += s * k[x] and dk[x] += s * q[x] (the attention backward's score step).
void Axpy2(int d, float s, const float* k, const float* q, float* dq, float* dk);
// sums[c] = sum of d[r * ldd + c] over r = 0 .. rows, in row order (a bias gradient: the rows
// read once, in place; Eigen's colwise sum of a row-major array walks each column instead).
void ColumnSums(int rows, int cols, const float* d, int ldd, float* sums);
// out[c] += ColumnSums(...)[c] (through a buffer of the calling thread).
void AddColumnSums(int rows, int cols, const float* d, int ldd, float* out);

}  // namespace mixture::kernels
