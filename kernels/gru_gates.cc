#include "kernels/gru_gates.h"

#include <cstdint>
#include <cstring>

#include "kernels/cpu_clones.h"

namespace mixture::kernels {
namespace {

inline float BitsToFloat(int32_t i) {
  float f;
  std::memcpy(&f, &i, sizeof f);
  return f;
}

inline int32_t FloatToBits(float f) {
  int32_t i;
  std::memcpy(&i, &f, sizeof i);
  return i;
}

// e^x - 1 for x in [-87, 88] (clamped outside), branch-free so loops vectorise: x = m ln2 + t
// with m the nearest integer (by adding and removing 1.5 * 2^23) and |t| <= ln2 / 2, e^t - 1 =
// t + t^2 p(t) with the Cephes degree-5 polynomial p, and e^x - 1 = 2^m (e^t - 1) + (2^m - 1),
// exact in its last step for m = 0 (so accurate near 0, where e^x - 1 would cancel).
inline float ExpM1(float x) {
  x = x < -87.0f ? -87.0f : (x > 88.0f ? 88.0f : x);
  const float shifted = x * 1.44269504088896341f + 12582912.0f;
  const float m = shifted - 12582912.0f;
  const int32_t mi = FloatToBits(shifted) - FloatToBits(12582912.0f);
  const float t = (x - m * 0.693359375f) - m * -2.12194440e-4f;
  float p = 1.9875691500e-4f;
  p = p * t + 1.3981999507e-3f;
  p = p * t + 8.3334519073e-3f;
  p = p * t + 4.1665795894e-2f;
  p = p * t + 1.6666665459e-1f;
  p = p * t + 5.0000001201e-1f;
  const float tm1 = p * t * t + t;
  const float scale = BitsToFloat((mi + 127) << 23);  // 2^m
  return scale * tm1 + (scale - 1.0f);
}

inline float Sigmoid(float x) { return 1.0f / (2.0f + ExpM1(-x)); }

// tanh x = -(e^{-2|x|} - 1) / (e^{-2|x|} + 1) with the sign of x.
inline float Tanh(float x) {
  const float ax = x < 0.0f ? -x : x;
  const float em1 = ExpM1(-2.0f * ax);
  const float t = -em1 / (2.0f + em1);
  return x < 0.0f ? -t : t;
}

// One row; with kKeep, r, z and n are stored too (a template, so neither loop branches).
template <bool kKeep>
inline void GatesRow(int H, const float* __restrict gq, const float* __restrict hq, const float* __restrict hp,
                     float* __restrict r, float* __restrict z, float* __restrict n, float* __restrict y) {
  for (int j = 0; j < H; ++j) {
    const float rj = Sigmoid(gq[j] + hq[j]);
    const float zj = Sigmoid(gq[H + j] + hq[H + j]);
    const float nj = Tanh(gq[2 * H + j] + rj * hq[2 * H + j]);
    y[j] = (1.0f - zj) * nj + zj * hp[j];
    if (kKeep) {
      r[j] = rj;
      z[j] = zj;
      n[j] = nj;
    }
  }
}

// One row of GruGatesBackward; ghn = the row's n block of gh, dgi / dgh the row's [3H].
inline void BackwardRow(int H, const float* __restrict d, const float* __restrict r, const float* __restrict z,
                        const float* __restrict n, const float* __restrict hp, const float* __restrict ghn,
                        float* __restrict dgi, float* __restrict dgh, float* __restrict next) {
  for (int j = 0; j < H; ++j) {
    const float dn = d[j] * (1.0f - z[j]) * (1.0f - n[j] * n[j]);  // w.r.t. n's argument
    const float dr = dn * ghn[j] * r[j] * (1.0f - r[j]);
    const float dz = d[j] * (hp[j] - n[j]) * z[j] * (1.0f - z[j]);
    dgi[j] = dr;
    dgi[H + j] = dz;
    dgi[2 * H + j] = dn;
    dgh[j] = dr;
    dgh[H + j] = dz;
    dgh[2 * H + j] = dn * r[j];
    next[j] = d[j] * z[j];
  }
}

}  // namespace

MIXTURE_AVX2_CLONES
void GruGatesForward(int rows, int H, float* gi, float* gh, const float* b_ih, const float* b_hh,
                     const float* hprev, float* r, float* z, float* n, float* y) {
  for (int q = 0; q < rows; ++q) {
    float* __restrict gq = gi + static_cast<int64_t>(q) * 3 * H;
    float* __restrict hq = gh + static_cast<int64_t>(q) * 3 * H;
    if (b_ih != nullptr) {
      for (int j = 0; j < 3 * H; ++j) {
        gq[j] += b_ih[j];
        hq[j] += b_hh[j];
      }
    }
    const int64_t e = static_cast<int64_t>(q) * H;
    if (r != nullptr) {
      GatesRow<true>(H, gq, hq, hprev + e, r + e, z + e, n + e, y + e);
    } else {
      GatesRow<false>(H, gq, hq, hprev + e, nullptr, nullptr, nullptr, y + e);
    }
  }
}

MIXTURE_AVX2_CLONES
void GruGatesBackward(int rows, int H, const float* dh, const float* r, const float* z, const float* n,
                      const float* hprev, const float* gh, float* dgi, float* dgh, float* next) {
  for (int q = 0; q < rows; ++q) {
    const int64_t e = static_cast<int64_t>(q) * H, g = 3 * e;
    BackwardRow(H, dh + e, r + e, z + e, n + e, hprev + e, gh + g + 2 * H, dgi + g, dgh + g, next + e);
  }
}

}  // namespace mixture::kernels
