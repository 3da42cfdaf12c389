// The attention pieces of the fused PPO pass (learner/fused_ppo.h): the attention
// communication's forward / backward (MHA + ReLU + residual + optional LayerNorm, §5.5) and the attention
// reverse model (FullAttentionMIMAgents, §5.6). The rest of the pass is learner/fused_ppo.cc
// (forward) and learner/fused_ppo_backward.cc.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <vector>

#include "common/logging.h"
#include "model/fused_layers.h"
#include "learner/fused_ppo_state.h"
#include "kernels/vector_ops.h"

namespace mixture::learner {
using namespace model::fused_kernels;  // NOLINT(build/namespaces)
using fused_ppo_detail::ClassBuffers;

void FusedPpo::State::CommForward(int V) {
  const CommShape shape{V, n, h, comm_heads};
  CommForwardPass(shape, z.data(), comm_in_w.w(), comm_in_b.w(), comm_out, layer_norm ? ln_w.w() : nullptr,
                  layer_norm ? ln_b.w() : nullptr, ln_eps, comm);
}

void FusedPpo::State::CommBackward(int V) {
  const int R = V * n, H = h;
  CommNormBackward(V);
  dco = dxr;
  ReluBackward(comm.co, dco);  // co > 0 where ReLU passed
  dmix.resize(static_cast<size_t>(R) * H);
  comm_out.Backward(R, comm.mix.data(), dco.data(), dmix.data());
  CommAttentionBackward(V);
  Gemm(true, false, 3 * H, H, R, 1.0f, dqkv.data(), 3 * H, z.data(), H, 1.0f, comm_in_w.g(), H);
  kernels::AddColumnSums(R, 3 * H, dqkv.data(), 3 * H, comm_in_b.g());
  Gemm(false, false, R, H, 3 * H, 1.0f, dqkv.data(), 3 * H, comm_in_w.w(), H, 1.0f, dz.data(), H);
}

void FusedPpo::State::CommNormBackward(int V) {
  const int H = h, R = V * n;
  if (!layer_norm) {  // Y = Z + ReLU(.): both branches get dY
    dxr = dyc;
    for (size_t x = 0; x < dxr.size(); ++x) dz[x] += dxr[x];
    return;
  }
  const float* gamma = ln_w.w();
  float* dgamma = ln_w.g();
  float* dbeta = ln_b.g();
  dxr.resize(static_cast<size_t>(R) * H);
  std::vector<float> dxh(H);
  for (int r = 0; r < R; ++r) {
    const float* dy = &dyc[static_cast<size_t>(r) * H];
    const float* xh = &comm.xhat[static_cast<size_t>(r) * H];
    for (int x = 0; x < H; ++x) {
      dxh[x] = dy[x] * gamma[x];
      dgamma[x] += dy[x] * xh[x];
      dbeta[x] += dy[x];
    }
    const double m1 = SumDouble(H, [&dxh](int x) { return static_cast<double>(dxh[x]); }) / H;
    const double m2 = SumDouble(H, [&dxh, xh](int x) { return static_cast<double>(dxh[x] * xh[x]); }) / H;
    float* out = &dxr[static_cast<size_t>(r) * H];
    float* dzr = &dz[static_cast<size_t>(r) * H];
    for (int x = 0; x < H; ++x) {
      out[x] = static_cast<float>(comm.rstd[r] * (dxh[x] - m1 - xh[x] * m2));
      dzr[x] += out[x];  // residual
    }
  }
}

void FusedPpo::State::CommAttentionBackward(int V) {
  const int N = n, H = h, heads = comm_heads, d = H / heads;
  const float scale = static_cast<float>(1.0 / std::sqrt(static_cast<double>(d)));
  dqkv.assign(static_cast<size_t>(V) * N * 3 * H, 0.0f);
  std::vector<float> da(N);
  for (int v = 0; v < V; ++v) {
    const float* base = &comm.qkv[static_cast<size_t>(v) * N * 3 * H];
    float* dbase = &dqkv[static_cast<size_t>(v) * N * 3 * H];
    for (int hd = 0; hd < heads; ++hd) {
      const float* a = &comm.att[(static_cast<size_t>(v) * heads + hd) * N * N];
      for (int i = 0; i < N; ++i) {
        const float* dm = &dmix[(static_cast<size_t>(v) * N + i) * H + hd * d];
        const float* row = a + i * N;
        float weighted = 0.0f;
        for (int j = 0; j < N; ++j) {
          const float* vv = base + j * 3 * H + 2 * H + hd * d;
          float* dvv = dbase + j * 3 * H + 2 * H + hd * d;
          const float dot = kernels::DotAxpy(d, dm, vv, row[j], dvv);
          da[j] = dot;
          weighted += row[j] * dot;
        }
        const float* q = base + i * 3 * H + hd * d;
        float* dq = dbase + i * 3 * H + hd * d;
        for (int j = 0; j < N; ++j) {
          const float ds = row[j] * (da[j] - weighted) * scale;
          const float* kk = base + j * 3 * H + H + hd * d;
          float* dk = dbase + j * 3 * H + H + hd * d;
          kernels::Axpy2(d, ds, kk, q, dq, dk);
        }
      }
    }
  }
}

// FullAttentionMIMAgents (§5.6): tokens ReLU(E_c([logits_j, z_j])) of all agents, per target
// agent a query token ReLU(D_c(logits_i)) last; RA_c attends from the last token only;
// z_hat_i = P(ReLU(out)).
void FusedPpo::State::AttentionMimForward(int V, double inv_v, FusedLosses* losses) {
  const int H = h;
  const float g_scale = static_cast<float>(lambda_mim * 2.0 * inv_v / H);
  MimTokensForward(V);
  for (int c = 0; c < layout.num_classes(); ++c) {
    ClassBuffers& cb = buf[c];
    const int rows = V * layout.cls(c).count;
    MimProjectionsForward(c, V);
    MimAttendForward(c, V);
    cb.m1.resize(static_cast<size_t>(rows) * H);
    nets[c].ra_out.Forward(rows, cb.mixed.data(), cb.m1.data());
    Relu(cb.m1);
    cb.zh.resize(cb.m1.size());
    projection.Forward(rows, cb.m1.data(), cb.zh.data());
    losses->mim += lambda_mim * MimError(c, V, g_scale) * inv_v / H;
  }
}

void FusedPpo::State::MimTokensForward(int V) {
  const int N = n, H = h, TL = team_logits;
  tokens.resize(static_cast<size_t>(V) * N * H);
  for (int c = 0; c < layout.num_classes(); ++c) {
    const core::ClassLayout& cl = layout.cls(c);
    ClassBuffers& cb = buf[c];
    const int nc = cl.count, A = cl.num_logits, rows = V * nc;
    cb.tin.resize(static_cast<size_t>(rows) * (A + H));
    for (int v = 0; v < V; ++v) {
      for (int a = 0; a < nc; ++a) {
        float* dst = &cb.tin[(static_cast<size_t>(v) * nc + a) * (A + H)];
        std::memcpy(dst, &lg[static_cast<size_t>(v) * TL + cl.logit_offset + a * A], sizeof(float) * A);
        std::memcpy(dst + A, &z[(static_cast<size_t>(v) * N + cl.first_agent + a) * H], sizeof(float) * H);
      }
    }
    cb.tok.resize(static_cast<size_t>(rows) * H);
    nets[c].embed.Forward(rows, cb.tin.data(), cb.tok.data());
    Relu(cb.tok);
    for (int v = 0; v < V; ++v) {
      std::memcpy(&tokens[(static_cast<size_t>(v) * N + cl.first_agent) * H], &cb.tok[static_cast<size_t>(v) * nc * H],
                  sizeof(float) * nc * H);
    }
  }
}

// Class c's queries, and the keys folded into them. Every agent's tokens are the same for all
// target agents, but RA_c attends from one query per target only, so the token keys and values are
// never formed: q_h . (W_k,h t + b_k,h) = (W_k,h^T q_h) . t + q_h . b_k,h, whose second term is
// the same for every token and drops out of the softmax; and sum_j w_j (W_v,h t_j + b_v,h) =
// W_v,h (sum_j w_j t_j) + b_v,h (the weights sum to 1). Keys and values then cost 2 H^2
// multiply-adds per target instead of 2 H^2 per token and class plus 2 H^2 for each target's own
// query token (docs/benchmarks_hard.md, "folded into its queries").
void FusedPpo::State::MimProjectionsForward(int c, int V) {
  const int H = h, heads = reverse_heads, d = H / heads;
  ClassBuffers& cb = buf[c];
  const ClassNets& net = nets[c];
  const int rows = V * layout.cls(c).count;
  const float* w_in = net.ra_in_w.w();
  const float* b_in = net.ra_in_b.w();
  cb.qt.resize(static_cast<size_t>(rows) * H);
  net.decode.Forward(rows, cb.lg.data(), cb.qt.data());
  Relu(cb.qt);
  cb.qq.resize(static_cast<size_t>(rows) * H);
  LinearRows(rows, H, H, cb.qt.data(), w_in, b_in, cb.qq.data());  // the first H rows of in_proj
  cb.qk.resize(static_cast<size_t>(rows) * heads * H);  // [rows, heads, H]: W_k,h^T q_h
  for (int hd = 0; hd < heads; ++hd) {
    Gemm(false, false, rows, H, d, 1.0f, cb.qq.data() + hd * d, H, w_in + static_cast<size_t>(H + hd * d) * H, H, 0.0f,
         cb.qk.data() + hd * H, heads * H);
  }
}

// Token j of a target row at step v: every agent's token, then the row's own query token.
static inline const float* MimToken(const std::vector<float>& tokens, const std::vector<float>& qt, int v, int N,
                                    int H, size_t q, int j) {
  return j < N ? &tokens[(static_cast<size_t>(v) * N + j) * H] : &qt[q * H];
}

void FusedPpo::State::MimAttendForward(int c, int V) {
  const int N = n, H = h, heads = reverse_heads, d = H / heads;
  const float scale = static_cast<float>(1.0 / std::sqrt(static_cast<double>(d)));
  const core::ClassLayout& cl = layout.cls(c);
  ClassBuffers& cb = buf[c];
  const int nc = cl.count, rows = V * nc;
  cb.w.resize(static_cast<size_t>(rows) * heads * (N + 1));
  cb.tbar.assign(static_cast<size_t>(rows) * heads * H, 0.0f);  // [rows, heads, H]: sum_j w_j t_j
  for (int v = 0; v < V; ++v) {
    for (int a = 0; a < nc; ++a) {
      const int i = cl.first_agent + a;
      const size_t q = static_cast<size_t>(v) * nc + a;
      for (int hd = 0; hd < heads; ++hd) {
        const float* qk = &cb.qk[(q * heads + hd) * H];
        float* wts = &cb.w[(q * heads + hd) * (N + 1)];
        float mx = -std::numeric_limits<float>::infinity();
        for (int j = 0; j <= N; ++j) {
          if (j < N && !include_self && j == i) {
            wts[j] = -std::numeric_limits<float>::infinity();
            continue;
          }
          wts[j] = kernels::Dot(H, qk, MimToken(tokens, cb.qt, v, N, H, q, j)) * scale;
          mx = std::max(mx, wts[j]);
        }
        float sum = 0.0f;
        for (int j = 0; j <= N; ++j) sum += (wts[j] = std::exp(wts[j] - mx));
        float* tb = &cb.tbar[(q * heads + hd) * H];
        for (int j = 0; j <= N; ++j) {
          wts[j] /= sum;
          if (wts[j] != 0.0f) kernels::Axpy(H, wts[j], MimToken(tokens, cb.qt, v, N, H, q, j), tb);
        }
      }
    }
  }
  const float* w_in = nets[c].ra_in_w.w();
  cb.mixed.resize(static_cast<size_t>(rows) * H);
  BiasRows(rows, H, nets[c].ra_in_b.w() + 2 * H, cb.mixed.data());
  for (int hd = 0; hd < heads; ++hd) {
    Gemm(false, true, rows, d, H, 1.0f, cb.tbar.data() + hd * H, heads * H, w_in + static_cast<size_t>(2 * H + hd * d) * H,
         H, 1.0f, cb.mixed.data() + hd * d, H);
  }
}

void FusedPpo::State::AttentionMimBackward(int V) {
  const int H = h;
  dtokens.assign(static_cast<size_t>(V) * n * H, 0.0f);
  for (int c = 0; c < layout.num_classes(); ++c) {
    ClassBuffers& cb = buf[c];
    const int rows = V * layout.cls(c).count;
    cb.dm1.resize(static_cast<size_t>(rows) * H);
    projection.Backward(rows, cb.m1.data(), cb.dzh.data(), cb.dm1.data());
    ReluBackward(cb.m1, cb.dm1);
    cb.dmixed.resize(static_cast<size_t>(rows) * H);
    nets[c].ra_out.Backward(rows, cb.mixed.data(), cb.dm1.data(), cb.dmixed.data());
    MimAttendBackward(c, V);
    MimProjectionsBackward(c, V);
  }
  MimTokensBackward(V);
}

// dmixed -> the value weights, the weighted token sums, the scores, the folded queries (dqk)
// and the tokens (dtokens; the query token's own part into dqt).
void FusedPpo::State::MimAttendBackward(int c, int V) {
  const int N = n, H = h, heads = reverse_heads, d = H / heads;
  const float scale = static_cast<float>(1.0 / std::sqrt(static_cast<double>(d)));
  ClassBuffers& cb = buf[c];
  const int nc = layout.cls(c).count, rows = V * nc;
  const float* w_in = nets[c].ra_in_w.w();
  float* dw_in = nets[c].ra_in_w.g();
  kernels::AddColumnSums(rows, H, cb.dmixed.data(), H, nets[c].ra_in_b.g() + 2 * H);
  cb.dtbar.resize(static_cast<size_t>(rows) * heads * H);
  for (int hd = 0; hd < heads; ++hd) {
    const size_t wv = static_cast<size_t>(2 * H + hd * d) * H;
    Gemm(true, false, d, H, rows, 1.0f, cb.dmixed.data() + hd * d, H, cb.tbar.data() + hd * H, heads * H, 1.0f, dw_in + wv, H);
    Gemm(false, false, rows, H, d, 1.0f, cb.dmixed.data() + hd * d, H, w_in + wv, H, 0.0f, cb.dtbar.data() + hd * H, heads * H);
  }
  std::vector<float> dw(N + 1);
  cb.dqk.assign(static_cast<size_t>(rows) * heads * H, 0.0f);
  cb.dqt.assign(static_cast<size_t>(rows) * H, 0.0f);
  for (int v = 0; v < V; ++v) {
    for (int a = 0; a < nc; ++a) {
      const size_t q = static_cast<size_t>(v) * nc + a;
      const auto dtoken = [&](int j) { return j < N ? &dtokens[(static_cast<size_t>(v) * N + j) * H] : &cb.dqt[q * H]; };
      for (int hd = 0; hd < heads; ++hd) {
        const float* wts = &cb.w[(q * heads + hd) * (N + 1)];
        const float* dtb = &cb.dtbar[(q * heads + hd) * H];
        float weighted = 0.0f;
        for (int j = 0; j <= N; ++j) {
          dw[j] = kernels::DotAxpy(H, dtb, MimToken(tokens, cb.qt, v, N, H, q, j), wts[j], dtoken(j));
          weighted += wts[j] * dw[j];
        }
        const float* qk = &cb.qk[(q * heads + hd) * H];
        float* dqk = &cb.dqk[(q * heads + hd) * H];
        for (int j = 0; j <= N; ++j) {
          if (wts[j] == 0.0f) continue;
          const float ds = wts[j] * (dw[j] - weighted) * scale;
          kernels::Axpy2(H, ds, MimToken(tokens, cb.qt, v, N, H, q, j), qk, dqk, dtoken(j));
        }
      }
    }
  }
}

// dqk -> the key weights and the queries; the queries -> the query weights and the query token
// (onto its part as a token, dqt); then D_c. The key bias gets no gradient: it drops out of the
// softmax (its gradient sum_j ds_j q_h is 0, the ds_j summing to 0).
void FusedPpo::State::MimProjectionsBackward(int c, int V) {
  const int H = h, TL = team_logits, heads = reverse_heads, d = H / heads;
  const core::ClassLayout& cl = layout.cls(c);
  ClassBuffers& cb = buf[c];
  const ClassNets& net = nets[c];
  const int nc = cl.count, rows = V * nc, A = cl.num_logits;
  const float* w_in = net.ra_in_w.w();
  float* dw_in = net.ra_in_w.g();
  cb.dq.resize(static_cast<size_t>(rows) * H);
  for (int hd = 0; hd < heads; ++hd) {
    const size_t wk = static_cast<size_t>(H + hd * d) * H;
    Gemm(false, true, rows, d, H, 1.0f, cb.dqk.data() + hd * H, heads * H, w_in + wk, H, 0.0f, cb.dq.data() + hd * d, H);
    Gemm(true, false, d, H, rows, 1.0f, cb.qq.data() + hd * d, H, cb.dqk.data() + hd * H, heads * H, 1.0f, dw_in + wk, H);
  }
  Gemm(true, false, H, H, rows, 1.0f, cb.dq.data(), H, cb.qt.data(), H, 1.0f, dw_in, H);
  kernels::AddColumnSums(rows, H, cb.dq.data(), H, net.ra_in_b.g());
  Gemm(false, false, rows, H, H, 1.0f, cb.dq.data(), H, w_in, H, 1.0f, cb.dqt.data(), H);
  ReluBackward(cb.qt, cb.dqt);
  cb.dtin.resize(static_cast<size_t>(rows) * A);
  net.decode.Backward(rows, cb.lg.data(), cb.dqt.data(), cb.dtin.data());
  for (int v = 0; v < V; ++v) {
    float* dl = &dlg[static_cast<size_t>(v) * TL + cl.logit_offset];
    const float* g = &cb.dtin[static_cast<size_t>(v) * nc * A];
    for (int x = 0; x < nc * A; ++x) dl[x] += g[x];
  }
}

void FusedPpo::State::MimTokensBackward(int V) {
  const int N = n, H = h, TL = team_logits;
  for (int c = 0; c < layout.num_classes(); ++c) {
    const core::ClassLayout& cl = layout.cls(c);
    ClassBuffers& cb = buf[c];
    const int nc = cl.count, rows = V * nc, A = cl.num_logits;
    cb.dtok.resize(static_cast<size_t>(rows) * H);
    for (int v = 0; v < V; ++v) {
      std::memcpy(&cb.dtok[static_cast<size_t>(v) * nc * H], &dtokens[(static_cast<size_t>(v) * N + cl.first_agent) * H],
                  sizeof(float) * nc * H);
    }
    ReluBackward(cb.tok, cb.dtok);
    cb.dtin.resize(static_cast<size_t>(rows) * (A + H));
    nets[c].embed.Backward(rows, cb.tin.data(), cb.dtok.data(), cb.dtin.data());
    for (int v = 0; v < V; ++v) {
      for (int a = 0; a < nc; ++a) {
        const float* g = &cb.dtin[(static_cast<size_t>(v) * nc + a) * (A + H)];
        float* dl = &dlg[static_cast<size_t>(v) * TL + cl.logit_offset + a * A];
        for (int x = 0; x < A; ++x) dl[x] += g[x];
        float* dzz = &dz[(static_cast<size_t>(v) * N + cl.first_agent + a) * H];
        for (int x = 0; x < H; ++x) dzz[x] += g[A + x];
      }
    }
  }
}

}  // namespace mixture::learner
