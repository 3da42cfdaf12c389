#include "kernels/vector_ops.h"

#include <cstdint>
#include <vector>

#include "kernels/cpu_clones.h"

namespace mixture::kernels {
namespace {

constexpr int kLanes = 16;  // partial sums of a dot product: two 8-lane vectors with AVX2

inline float SumLanes(const float* acc) {
  float s = 0.0f;
  for (int l = 0; l < kLanes; ++l) s += acc[l];
  return s;
}

}  // namespace

MIXTURE_AVX2_CLONES
float Dot(int d, const float* __restrict a, const float* __restrict b) {
  float acc[kLanes] = {};
  int x = 0;
  for (; x + kLanes <= d; x += kLanes) {
    for (int l = 0; l < kLanes; ++l) acc[l] += a[x + l] * b[x + l];
  }
  float s = SumLanes(acc);
  for (; x < d; ++x) s += a[x] * b[x];
  return s;
}

MIXTURE_AVX2_CLONES
void Axpy(int d, float alpha, const float* __restrict x, float* __restrict y) {
  for (int i = 0; i < d; ++i) y[i] += alpha * x[i];
}

MIXTURE_AVX2_CLONES
float DotAxpy(int d, const float* __restrict dm, const float* __restrict v, float w, float* __restrict dv) {
  float acc[kLanes] = {};
  int x = 0;
  for (; x + kLanes <= d; x += kLanes) {
    for (int l = 0; l < kLanes; ++l) {
      acc[l] += dm[x + l] * v[x + l];
      dv[x + l] += w * dm[x + l];
    }
  }
  float s = SumLanes(acc);
  for (; x < d; ++x) {
    s += dm[x] * v[x];
    dv[x] += w * dm[x];
  }
  return s;
}

MIXTURE_AVX2_CLONES
void Axpy2(int d, float s, const float* __restrict k, const float* __restrict q, float* __restrict dq,
           float* __restrict dk) {
  for (int x = 0; x < d; ++x) {
    dq[x] += s * k[x];
    dk[x] += s * q[x];
  }
}

MIXTURE_AVX2_CLONES
void ColumnSums(int rows, int cols, const float* __restrict d, int ldd, float* __restrict sums) {
  for (int c = 0; c < cols; ++c) sums[c] = 0.0f;
  for (int r = 0; r < rows; ++r) {
    const float* __restrict row = d + static_cast<int64_t>(r) * ldd;
    for (int c = 0; c < cols; ++c) sums[c] += row[c];
  }
}

void AddColumnSums(int rows, int cols, const float* d, int ldd, float* out) {
  thread_local std::vector<float> sums;
  sums.resize(cols);
  ColumnSums(rows, cols, d, ldd, sums.data());
  for (int c = 0; c < cols; ++c) out[c] += sums[c];
}

}  // namespace mixture::kernels
