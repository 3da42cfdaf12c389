// Layers over raw buffers shared by the fused passes (learner/fused_ppo.h) and the fused sampler
// (actor/fused_sampler.h): a LibTorch parameter with its gradient buffer, dense layers, ReLU, the
// attention communication's forward pass, one-hot and critic input rows. Private to the fused_*.cc
// files; includes <torch/torch.h> and Eigen.
#pragma once

#include <torch/torch.h>

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <vector>

#include "model/layers.h"
#include "kernels/gemm.h"
#include "kernels/small_gemm.h"
#include "kernels/sparse_rows.h"
#include "core/team_layout.h"
#include "kernels/vector_ops.h"

namespace mixture::model::fused_kernels {

using RowArray = Eigen::Array<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

using kernels::Gemm;

// Products x W^T + b with at most this many inputs start from the bias (c = b, then the
// product added with beta 1): no pass that zeroes c and no second pass that adds b. The same
// floats as adding b after the product whenever the BLAS sums k in one block (OpenBLAS 0.3.21's
// Zen kernel does up to k = 320: checked bit for bit against beta 0 + bias at the passes'
// shapes), and always in SmallGemm; above that only the rounding differs.
inline constexpr int kBiasFirstMaxIn = 256;

// rows copies of b [cols] into c [rows, cols] (the start of a product that adds onto its bias).
inline void BiasRows(int rows, int cols, const float* b, float* c) {
  for (int r = 0; r < rows; ++r) std::memcpy(c + static_cast<int64_t>(r) * cols, b, sizeof(float) * cols);
}

// A parameter and the gradient buffer the fused pass owns for it.
struct Param {
  torch::Tensor value, grad;
  const float* w() const { return value.data_ptr<float>(); }
  float* g() const { return grad.data_ptr<float>(); }
};

// y[rows, out] = x[rows, in] W^T + b, W [out, in] (row stride in). With in <= kBiasFirstMaxIn
// y starts from b and the product is added (no zeroing pass, no second pass for b).
inline void LinearRows(int rows, int out, int in, const float* x, const float* w, const float* b, float* y) {
  if (in <= kBiasFirstMaxIn) {
    BiasRows(rows, out, b, y);
    Gemm(false, true, rows, out, in, 1.0f, x, in, w, in, 1.0f, y, out);
    return;
  }
  Gemm(false, true, rows, out, in, 1.0f, x, in, w, in, 0.0f, y, out);
  for (int r = 0; r < rows; ++r) {
    float* yr = y + static_cast<int64_t>(r) * out;
    for (int j = 0; j < out; ++j) yr[j] += b[j];
  }
}

// A Linear layer: weight [out, in], bias [out].
struct Dense {
  Param weight, bias;
  int in = 0, out = 0;

  // y[rows, out] = x[rows, in] W^T + b.
  void Forward(int rows, const float* x, float* y) const { LinearRows(rows, out, in, x, weight.w(), bias.w(), y); }
  // Accumulates dW += dy^T x, db += sum of dy rows; dx = dy W when dx is not null.
  void Backward(int rows, const float* x, const float* dy, float* dx) const {
    Gemm(true, false, out, in, rows, 1.0f, dy, out, x, in, 1.0f, weight.g(), in);
    kernels::AddColumnSums(rows, out, dy, out, bias.g());
    if (dx != nullptr) Gemm(false, false, rows, in, out, 1.0f, dy, out, weight.w(), in, 0.0f, dx, in);
  }
  // Forward and Backward (without dx) of a first layer whose input rows are given by their
  // nonzeros (kernels/sparse_rows.h): the same values up to float rounding.
  void ForwardSparse(const kernels::SparseRows& x, float* y) const {
    kernels::SparseTimesTransposed(x, weight.w(), out, bias.w(), y, out);
  }
  void BackwardSparse(const kernels::SparseRows& x, const float* dy) const {
    kernels::SparseWeightGradient(x, dy, out, out, weight.g());
    kernels::AddColumnSums(x.rows(), out, dy, out, bias.g());
  }
};

// A Linear layer's weights without a gradient buffer (forward only).
inline Dense DenseOf(const torch::nn::Linear& l) {
  Dense d;
  d.weight.value = l->weight;
  d.bias.value = l->bias;
  d.out = static_cast<int>(l->weight.size(0));
  d.in = static_cast<int>(l->weight.size(1));
  return d;
}

inline std::vector<Dense> DenseLayers(Mlp& mlp) {
  std::vector<Dense> out;
  for (const torch::nn::Linear& l : mlp->layers()) out.push_back(DenseOf(l));
  return out;
}

inline void Relu(std::vector<float>& x) {
  Eigen::Map<Eigen::ArrayXf> xs(x.data(), x.size());
  xs = xs.max(0.0f);
}

// dx *= (x > 0), x the ReLU output.
inline void ReluBackward(const std::vector<float>& x, std::vector<float>& dx) {
  const size_t n = dx.size();
  const Eigen::Map<const Eigen::ArrayXf> xs(x.data(), n);
  Eigen::Map<Eigen::ArrayXf> ds(dx.data(), n);
  ds = (xs > 0.0f).select(ds, 0.0f);
}

// sum of term(i) (a double) over i < n in 8 partial sums: independent chains the CPU overlaps
// (one double sum is a chain of n dependent adds). The LayerNorm's moments.
template <typename Term>
inline double SumDouble(int n, Term term) {
  double part[8] = {};
  int i = 0;
  for (; i + 8 <= n; i += 8) {
    for (int l = 0; l < 8; ++l) part[l] += term(i + l);
  }
  double sum = 0.0;
  for (; i < n; ++i) sum += term(i);
  for (int l = 0; l < 8; ++l) sum += part[l];
  return sum;
}

// Buffers of the attention communication's forward pass (what its backward needs).
struct CommBuffers {
  std::vector<float> qkv, att, mix, co, xhat, rstd, y;
};

// The attention communication's sizes: V steps of N agents, H features split into `heads`
// heads of d = H / heads features (ModelConfig::comm_heads).
struct CommShape {
  int V = 0, N = 0, H = 0, heads = 2;
};

// MHA(Z, Z, Z) before its output projection over the N agents of each of V steps: z [V, N, H]
// -> cm.qkv [V, N, 3H], cm.att [V, heads, N, N] (softmax weights), cm.mix [V, N, H].
inline void CommAttend(const CommShape& s, const float* z, const float* in_w, const float* in_b, CommBuffers& cm) {
  const int V = s.V, N = s.N, H = s.H, R = V * N, heads = s.heads, d = H / heads;
  const float scale = static_cast<float>(1.0 / std::sqrt(static_cast<double>(d)));
  std::vector<float>& qkv = cm.qkv;
  std::vector<float>& att = cm.att;
  std::vector<float>& mix = cm.mix;
  qkv.resize(static_cast<size_t>(R) * 3 * H);
  LinearRows(R, 3 * H, H, z, in_w, in_b, qkv.data());
  att.resize(static_cast<size_t>(V) * heads * N * N);
  mix.assign(static_cast<size_t>(R) * H, 0.0f);
  for (int v = 0; v < V; ++v) {
    const float* base = &qkv[static_cast<size_t>(v) * N * 3 * H];
    for (int hd = 0; hd < heads; ++hd) {
      float* a = &att[(static_cast<size_t>(v) * heads + hd) * N * N];
      for (int i = 0; i < N; ++i) {
        const float* q = base + i * 3 * H + hd * d;
        float* row = a + i * N;
        float mx = -std::numeric_limits<float>::infinity();
        for (int j = 0; j < N; ++j) {
          row[j] = kernels::Dot(d, q, base + j * 3 * H + H + hd * d) * scale;
          mx = std::max(mx, row[j]);
        }
        float sum = 0.0f;
        for (int j = 0; j < N; ++j) sum += (row[j] = std::exp(row[j] - mx));
        float* out = &mix[(static_cast<size_t>(v) * N + i) * H + hd * d];
        for (int j = 0; j < N; ++j) {
          row[j] /= sum;
          kernels::Axpy(d, row[j], base + j * 3 * H + 2 * H + hd * d, out);
        }
      }
    }
  }
}

// Y = LayerNorm(Z + ReLU(MHA(Z, Z, Z))) over the N agents of each of V steps (§5.5), or
// Z + ReLU(MHA(Z, Z, Z)) when gamma is null: z and y are [V, N, H]; the buffers keep what the
// backward pass needs (xhat and rstd only with the LayerNorm).
inline void CommForwardPass(const CommShape& s, const float* z, const float* in_w, const float* in_b,
                            const Dense& out_proj, const float* gamma, const float* beta, double eps,
                            CommBuffers& cm) {
  const int R = s.V * s.N, H = s.H;
  CommAttend(s, z, in_w, in_b, cm);
  cm.co.resize(static_cast<size_t>(R) * H);
  out_proj.Forward(R, cm.mix.data(), cm.co.data());
  cm.y.resize(cm.co.size());
  if (gamma == nullptr) {
    for (size_t x = 0; x < cm.y.size(); ++x) cm.y[x] = z[x] + std::max(cm.co[x], 0.0f);
    return;
  }
  cm.xhat.resize(cm.co.size());
  cm.rstd.resize(R);
  for (int r = 0; r < R; ++r) {
    const float* zr = z + static_cast<size_t>(r) * H;
    const float* cr = &cm.co[static_cast<size_t>(r) * H];
    float* xr = &cm.xhat[static_cast<size_t>(r) * H];
    for (int x = 0; x < H; ++x) xr[x] = zr[x] + std::max(cr[x], 0.0f);
    const double mean = SumDouble(H, [xr](int x) { return static_cast<double>(xr[x]); }) / H;
    const double var = SumDouble(H, [xr, mean](int x) { return (xr[x] - mean) * (xr[x] - mean); });
    const float rs = static_cast<float>(1.0 / std::sqrt(var / H + eps));
    cm.rstd[r] = rs;
    float* yr = &cm.y[static_cast<size_t>(r) * H];
    for (int x = 0; x < H; ++x) {
      xr[x] = static_cast<float>((xr[x] - mean) * rs);
      yr[x] = xr[x] * gamma[x] + beta[x];
    }
  }
}

// Team step `row`'s one-hot actions (and messages, with comm) into oh [TL] (team logit
// layout; oh must be zero): the critic's and the discriminator's action inputs.
inline void OneHotRow(const core::TeamLayout& layout, const int64_t* actions, const int64_t* messages, int64_t row,
                      float* oh) {
  const int N = layout.num_agents(), k = layout.comm_size();
  for (int i = 0; i < N; ++i) {
    float* o = oh + layout.logit_offset(i);
    o[k + actions[row * N + i]] = 1.0f;
    if (k > 0) o[messages[row * N + i]] = 1.0f;
  }
}

// Agent i's critic input [o_j, onehot_j of `others` in order; o_i] of one team step (obs
// [F], onehot [TL]) into dst.
inline void CriticInputRow(const core::TeamLayout& layout, const std::vector<int>& others, int i, const float* obs,
                           const float* onehot, float* dst) {
  for (int j : others) {
    const int O = layout.obs_size(j), A = layout.num_logits(j);
    std::memcpy(dst, obs + layout.obs_offset(j), sizeof(float) * O);
    std::memcpy(dst + O, onehot + layout.logit_offset(j), sizeof(float) * A);
    dst += O + A;
  }
  std::memcpy(dst, obs + layout.obs_offset(i), sizeof(float) * layout.obs_size(i));
}

// The nonzeros of every agent's observation in team steps rows[0 .. count) (rows null: 0, 1,
// ...) of obs [.., F]: row s * N + j of `out` is agent j's at step s, columns from its
// observation's start. What the sparse first layers (critic, discriminator) assemble their
// input rows from.
inline void ObservationNonzeros(const core::TeamLayout& layout, const float* obs, const int64_t* rows, int64_t count,
                                kernels::SparseRows* out) {
  const int N = layout.num_agents(), F = layout.team_obs_size();
  int widest = 0;
  for (int j = 0; j < N; ++j) widest = std::max(widest, layout.obs_size(j));
  out->Clear(widest);
  for (int64_t s = 0; s < count; ++s) {
    const float* o = obs + (rows != nullptr ? rows[s] : s) * F;
    for (int j = 0; j < N; ++j) {
      out->AppendDense(0, o + layout.obs_offset(j), layout.obs_size(j));
      out->EndRow();
    }
  }
}

// CriticInputRow as nonzeros, appended to the open row of `dst`: agent j's observation is row
// step * N + j of `obs_nz` (ObservationNonzeros), its one-hot action and message those of team
// step `row` of actions / messages [.., N] (messages null without comm).
inline void AppendCriticInput(const core::TeamLayout& layout, const std::vector<int>& others, int i,
                              const kernels::SparseRows& obs_nz, int64_t step, const int64_t* actions,
                              const int64_t* messages, int64_t row, kernels::SparseRows* dst) {
  const int N = layout.num_agents(), k = layout.comm_size();
  int at = 0;
  for (int j : others) {
    const int O = layout.obs_size(j);
    dst->AppendRowOf(obs_nz, static_cast<int>(step * N + j), at);
    if (k > 0) dst->Append(at + O + static_cast<int>(messages[row * N + j]), 1.0f);
    dst->Append(at + O + k + static_cast<int>(actions[row * N + j]), 1.0f);
    at += O + layout.num_logits(j);
  }
  dst->AppendRowOf(obs_nz, static_cast<int>(step * N + i), at);
}

}  // namespace mixture::model::fused_kernels
