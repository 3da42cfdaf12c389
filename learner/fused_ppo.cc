#include "learner/fused_ppo.h"

#include <chrono>
#include <numeric>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>
#include <vector>

#include "common/logging.h"
#include "model/fused_layers.h"
#include "learner/fused_ppo_state.h"
#include "kernels/gru_gates.h"
#include "model/critic.h"
#include "model/reverse_models.h"
#include "model/team_policy.h"
#include "core/trainer_config.h"

namespace mixture::learner {
using namespace model::fused_kernels;  // NOLINT(build/namespaces)
using fused_ppo_detail::ClassBuffers;

FusedLosses FusedPpo::State::Run(const FusedBatch& b) {
  ZeroGradients();
  bc_mode = false;
  return Pass(b);
}

FusedLosses FusedPpo::State::RunBc(const FusedBatch& b, double weight, float* final_hidden) {
  bc_mode = true;
  bc_weight = weight;
  FusedLosses losses = Pass(b);
  bc_mode = false;
  FinalHidden(b, final_hidden);
  return losses;
}

void FusedPpo::State::FinalHidden(const FusedBatch& b, float* out) const {
  // The state after each segment's last step (rows of the GRU output).
  const int N = n, H = h, L = static_cast<int>(b.L);
  for (int j = 0; j < static_cast<int>(b.B); ++j) {
    const int bb = order[j], t = len[bb] - 1;
    if (t < 0) {
      std::memcpy(out + static_cast<size_t>(bb) * N * H, b.h0 + static_cast<size_t>(b.h0_rows ? b.h0_rows[bb] : bb) * N * H,
                  sizeof(float) * N * H);
      continue;
    }
    MIXTURE_CHECK(t < L && j < nt[t]);
    std::memcpy(out + static_cast<size_t>(bb) * N * H, &z[static_cast<size_t>(off[t] + j) * N * H],
                sizeof(float) * N * H);
  }
}

int FusedPpo::State::Prepare(const FusedBatch& b) {
  // Segment lengths (prefix masks), longest first: at step t the segments still running are
  // a prefix of that order, so every GRU step is one product over contiguous rows.
  const int L = static_cast<int>(b.L), B = static_cast<int>(b.B);
  len.assign(B, 0);
  for (int bb = 0; bb < B; ++bb) {
    if (b.lengths != nullptr) {
      MIXTURE_CHECK(b.lengths[bb] >= 0 && b.lengths[bb] <= L);
      len[bb] = static_cast<int>(b.lengths[bb]);
      continue;
    }
    int t = 0;
    while (t < L && b.mask[t * B + bb] > 0.0f) ++t;
    for (int u = t; u < L; ++u) MIXTURE_CHECK(!(b.mask[u * B + bb] > 0.0f));
    len[bb] = t;
  }
  order.resize(B);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int x, int y) { return len[x] > len[y]; });
  nt.assign(L, 0);
  off.assign(L + 1, 0);
  for (int t = 0; t < L; ++t) {
    for (int bb = 0; bb < B; ++bb) nt[t] += len[bb] > t ? 1 : 0;
    off[t + 1] = off[t] + nt[t];
  }
  const int V = off[L];
  src.resize(V);
  for (int t = 0; t < L; ++t) {
    for (int j = 0; j < nt[t]; ++j) {
      const int64_t cell = static_cast<int64_t>(t) * B + order[j];
      src[off[t] + j] = b.rows != nullptr ? b.rows[cell] : cell;
    }
  }
  return V;
}

void FusedPpo::State::AdvantageStats(const FusedBatch& b, Shared* sh) const {
  const int N = n, V = static_cast<int>(src.size());
  const double inv_v = 1.0 / V;
  sh->adv_mean.assign(N, 0.0);
  sh->adv_scale.assign(N, 0.0);
  for (int i = 0; i < N; ++i) {
    double mean = 0.0, var = 0.0;
    for (int v = 0; v < V; ++v) mean += b.advantages[static_cast<int64_t>(src[v]) * N + i];
    mean *= inv_v;
    for (int v = 0; v < V; ++v) {
      const double d = b.advantages[static_cast<int64_t>(src[v]) * N + i] - mean;
      var += d * d;
    }
    sh->adv_mean[i] = mean;
    sh->adv_scale[i] = 1.0 / (std::sqrt(var * inv_v) + 1e-8);
  }
}

void FusedPpo::State::Draw(Shared* sh) {
  const int C = layout.num_classes();
  sh->head.assign(C, {});
  sh->mim.assign(C, {});
  sh->critic.assign(C, {});
  for (int c = 0; c < C; ++c) {
    const core::ClassLayout& cl = layout.cls(c);
    sh->head[c].assign(cl.count, {});
    if (!fully_connected) continue;
    for (int a = 0; a < cl.count; ++a) sh->head[c][a] = policy.head_permuter().DrawOthers(cl.first_agent + a);
  }
  if (bc_mode) return;
  for (int c = 0; c < C && mim; ++c) {
    const core::ClassLayout& cl = layout.cls(c);
    for (int a = 0; a < cl.count; ++a) {
      sh->mim[c].push_back(policy.mlp_reverse_model()->permuter().DrawOthers(cl.first_agent + a));
    }
  }
  for (int c = 0; c < C; ++c) {
    const core::ClassLayout& cl = layout.cls(c);
    for (int a = 0; a < cl.count; ++a) sh->critic[c].push_back(critic.permuter().DrawOthers(cl.first_agent + a));
  }
}

FusedLosses FusedPpo::State::Compute(const FusedBatch& b, int V, const Shared& sh) {
  FusedLosses losses;
  if (V == 0) return losses;
  const auto start = std::chrono::steady_clock::now();
  Forward(b, V, sh, &losses);
  const auto mid = std::chrono::steady_clock::now();
  Backward(V);
  losses.forward_seconds = std::chrono::duration<double>(mid - start).count();
  losses.backward_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - mid).count();
  return losses;
}

FusedLosses FusedPpo::State::Pass(const FusedBatch& b) {
  const int V = Prepare(b);
  Shared sh;
  if (V > 0) {
    sh.total_v = V;
    if (!bc_mode) AdvantageStats(b, &sh);
    Draw(&sh);
  }
  const FusedLosses losses = Compute(b, V, sh);
  for (Param& p : params) p.value.mutable_grad() = p.grad;
  return losses;
}

void FusedPpo::State::Forward(const FusedBatch& b, int V, const Shared& sh, FusedLosses* losses) {
  const double inv_v = 1.0 / sh.total_v;  // the whole minibatch's steps, also when split
  EncoderGruForward(b, V);
  if (attention_comm) CommForward(V);
  HeadsForward(V, sh);
  PolicyLossForward(b, V, sh, inv_v, losses);
  if (bc_mode) return;
  if (mim) MlpMimForward(V, sh, inv_v, losses);
  if (attention_mim) AttentionMimForward(V, inv_v, losses);
  CriticForward(b, V, sh, inv_v, losses);
}

void FusedPpo::State::EncoderGruForward(const FusedBatch& b, int V) {
  const int N = n, F = f, H = h;
  z.resize(static_cast<size_t>(V) * N * H);  // every agent's rows written below
  // Encoder + GRU per class.
  for (int c = 0; c < layout.num_classes(); ++c) {
    const core::ClassLayout& cl = layout.cls(c);
    const ClassNets& net = nets[c];
    ClassBuffers& cb = buf[c];
    const int nc = cl.count, O = cl.obs_size, rows = V * nc;
    // The observations as nonzeros (vision grids are mostly zero); dense when that does not pay.
    cb.xin_nz.Clear(O);
    for (int v = 0; v < V; ++v) {
      const float* o = b.obs + static_cast<int64_t>(src[v]) * F + cl.obs_offset;
      for (int a = 0; a < nc; ++a) {
        cb.xin_nz.AppendDense(0, o + a * O, O);
        cb.xin_nz.EndRow();
      }
    }
    cb.enc.resize(static_cast<size_t>(rows) * H);
    cb.xin_sparse = cb.xin_nz.Density() <= kernels::kSparseMaxDensity;
    if (cb.xin_sparse) {
      net.encoder.ForwardSparse(cb.xin_nz, cb.enc.data());
    } else {
      cb.xin.resize(static_cast<size_t>(rows) * O);
      for (int v = 0; v < V; ++v) {
        std::memcpy(&cb.xin[static_cast<size_t>(v) * nc * O], b.obs + static_cast<int64_t>(src[v]) * F + cl.obs_offset,
                    sizeof(float) * nc * O);
      }
      net.encoder.Forward(rows, cb.xin.data(), cb.enc.data());
    }
    Relu(cb.enc);
    // gi = b_ih + enc W_ih^T, the product added onto the bias (fused_kernels::BiasRows).
    cb.gi.resize(static_cast<size_t>(rows) * 3 * H);
    gru_bias_first = H <= kBiasFirstMaxIn;
    if (gru_bias_first) BiasRows(rows, 3 * H, net.b_ih.w(), cb.gi.data());
    Gemm(false, true, rows, 3 * H, H, 1.0f, cb.enc.data(), H, net.w_ih.w(), H, gru_bias_first ? 1.0f : 0.0f,
         cb.gi.data(), 3 * H);
    GruStepsForward(b, c, rows);
    for (int v = 0; v < V; ++v) {
      std::memcpy(&z[(static_cast<size_t>(v) * N + cl.first_agent) * H], &cb.y[static_cast<size_t>(v) * nc * H],
                  sizeof(float) * nc * H);
    }
  }
}

void FusedPpo::State::GruStepsForward(const FusedBatch& b, int c, int rows) {
  const int L = static_cast<int>(b.L), N = n, H = h;
  const core::ClassLayout& cl = layout.cls(c);
  const ClassNets& net = nets[c];
  ClassBuffers& cb = buf[c];
  const int nc = cl.count;
  auto h0_row = [&b](int segment) -> int64_t { return b.h0_rows != nullptr ? b.h0_rows[segment] : segment; };
  cb.gh.resize(cb.gi.size());
  cb.hprev.resize(static_cast<size_t>(rows) * H);
  cb.r.resize(cb.hprev.size());
  cb.z.resize(cb.hprev.size());
  cb.n.resize(cb.hprev.size());
  cb.y.resize(cb.hprev.size());
  // The recurrent weight transposed once: every step's product then reads it in place.
  cb.w_hh_t.resize(static_cast<size_t>(3) * H * H);
  kernels::Transpose(3 * H, H, net.w_hh.w(), H, cb.w_hh_t.data(), 3 * H);
  for (int t = 0; t < L && nt[t] > 0; ++t) {
    const int q0 = off[t] * nc, cnt = nt[t] * nc;
    float* hp = &cb.hprev[static_cast<size_t>(q0) * H];
    if (t == 0) {
      for (int j = 0; j < nt[0]; ++j) {
        std::memcpy(hp + static_cast<size_t>(j) * nc * H, b.h0 + (h0_row(order[j]) * N + cl.first_agent) * H,
                    sizeof(float) * nc * H);
      }
    } else {
      std::memcpy(hp, &cb.y[static_cast<size_t>(off[t - 1]) * nc * H], sizeof(float) * cnt * H);
    }
    float* gh = &cb.gh[static_cast<size_t>(q0) * 3 * H];
    if (gru_bias_first) BiasRows(cnt, 3 * H, net.b_hh.w(), gh);
    Gemm(false, false, cnt, 3 * H, H, 1.0f, hp, H, cb.w_hh_t.data(), 3 * H, gru_bias_first ? 1.0f : 0.0f, gh, 3 * H);
    GruGatesForward(cb, net, q0, cnt);
  }
}

// The gates of one step block (rows q0 .. q0 + cnt: gi, gh hold the input and hidden
// products) at once (kernels/gru_gates.h): r, z, n and the new state y.
void FusedPpo::State::GruGatesForward(ClassBuffers& cb, const ClassNets& net, int q0, int cnt) {
  const int H = h;
  const size_t e0 = static_cast<size_t>(q0) * H, g0 = e0 * 3;
  kernels::GruGatesForward(cnt, H, &cb.gi[g0], &cb.gh[g0], gru_bias_first ? nullptr : net.b_ih.w(),
                           gru_bias_first ? nullptr : net.b_hh.w(), &cb.hprev[e0], &cb.r[e0], &cb.z[e0], &cb.n[e0],
                           &cb.y[e0]);
}

void FusedPpo::State::HeadsForward(int V, const Shared& sh) {
  const int N = n, H = h, TL = team_logits;
  lg.resize(static_cast<size_t>(V) * TL);  // every class's logits written below
  // Heads: fully-connected inputs [z_j of the other agents, permuted; z_i], z_i, or the
  // attention output y_i.
  const std::vector<float>& head_src = attention_comm ? comm.y : z;
  for (int c = 0; c < layout.num_classes(); ++c) {
    const core::ClassLayout& cl = layout.cls(c);
    ClassBuffers& cb = buf[c];
    const int nc = cl.count, A = cl.num_logits, rows = V * nc;
    const int hin = nets[c].head.in;
    cb.hi.resize(static_cast<size_t>(rows) * hin);
    cb.head_others.assign(nc, {});
    for (int a = 0; a < nc; ++a) {
      const int i = cl.first_agent + a;
      cb.head_others[a] = sh.head[c][a];
      std::vector<int> slots = sh.head[c][a];
      slots.push_back(i);
      for (int v = 0; v < V; ++v) {
        float* dst = &cb.hi[(static_cast<size_t>(v) * nc + a) * hin];
        for (size_t s = 0; s < slots.size(); ++s) {
          std::memcpy(dst + s * H, &head_src[(static_cast<size_t>(v) * N + slots[s]) * H], sizeof(float) * H);
        }
      }
    }
    cb.lg.resize(static_cast<size_t>(rows) * A);
    nets[c].head.Forward(rows, cb.hi.data(), cb.lg.data());
    for (int v = 0; v < V; ++v) {
      std::memcpy(&lg[static_cast<size_t>(v) * TL + cl.logit_offset], &cb.lg[static_cast<size_t>(v) * nc * A],
                  sizeof(float) * nc * A);
    }
  }
}

void FusedPpo::State::PolicyLossForward(const FusedBatch& b, int V, const Shared& sh, double inv_v, FusedLosses* losses) {
  const int N = n;
  LogProbs(b, V);
  dlg.assign(lg.size(), 0.0f);
  dz.assign(z.size(), 0.0f);
  if (bc_mode) {
    // d(-w * sum_i mean_v lp) / d logits = -w / V * (onehot - softmax), per part.
    const float g_lp = static_cast<float>(-bc_weight * inv_v);
    for (int v = 0; v < V; ++v) {
      const int64_t row = src[v];
      for (int i = 0; i < N; ++i) {
        losses->policy -= lp[static_cast<size_t>(v) * N + i] * inv_v;
        LogProbGrad(b, v, i, row, g_lp);
      }
    }
    return;
  }
  // PPO clipped surrogate on the normalised advantages.
  const float lo = static_cast<float>(1.0 - clip), hi = static_cast<float>(1.0 + clip);
  for (int i = 0; i < N; ++i) {
    const double mean = sh.adv_mean[i], scale = sh.adv_scale[i];
    for (int v = 0; v < V; ++v) {
      const int64_t row = src[v];
      const float adv = static_cast<float>((b.advantages[row * N + i] - mean) * scale);
      const float ratio = std::exp(lp[static_cast<size_t>(v) * N + i] - b.old_log_probs[row * N + i]);
      const float clipped = std::min(std::max(ratio, lo), hi);
      const float s1 = ratio * adv, s2 = clipped * adv;
      losses->policy -= std::min(s1, s2) * inv_v;
      const float in_range = (ratio >= lo && ratio <= hi) ? 1.0f : 0.0f;
      const float g_ratio = s1 < s2 ? adv : (s1 > s2 ? adv * in_range : 0.5f * adv * (1.0f + in_range));
      LogProbGrad(b, v, i, row, static_cast<float>(-inv_v) * g_ratio * ratio);
    }
  }
}

void FusedPpo::State::LogProbs(const FusedBatch& b, int V) {
  const int N = n, TL = team_logits;
  lp.assign(static_cast<size_t>(V) * N, 0.0f);
  std::vector<float>& prob = buf[0].prob;  // scratch, team layout [V, TL]
  prob.resize(lg.size());
  auto log_softmax_pick = [](const float* l, float* p, int size, int pick) {
    float mx = l[0];
    for (int x = 1; x < size; ++x) mx = std::max(mx, l[x]);
    float sum = 0.0f;
    for (int x = 0; x < size; ++x) sum += std::exp(l[x] - mx);
    const float lse = mx + std::log(sum);
    for (int x = 0; x < size; ++x) p[x] = std::exp(l[x] - lse);
    return l[pick] - lse;
  };
  for (int v = 0; v < V; ++v) {
    const int64_t row = src[v];
    for (int i = 0; i < N; ++i) {
      const core::ClassLayout& cl = layout.cls(layout.agent_class(i));
      const int o = layout.logit_offset(i);
      const float* l = &lg[static_cast<size_t>(v) * TL + o];
      float* p = &prob[static_cast<size_t>(v) * TL + o];
      float value = log_softmax_pick(l + k, p + k, cl.num_actions, static_cast<int>(b.actions[row * N + i]));
      if (k > 0) value += log_softmax_pick(l, p, k, static_cast<int>(b.messages[row * N + i]));
      lp[static_cast<size_t>(v) * N + i] = value;
    }
  }
}

void FusedPpo::State::MlpMimForward(int V, const Shared& sh, double inv_v, FusedLosses* losses) {
  const int N = n, H = h, TL = team_logits;
  // MIM reverse model: z_hat_i = MLP([logits_j, z_j] of the others, permuted; logits_i).
  const int in_m = TL + (N - 1) * H;
  const float g_scale = static_cast<float>(lambda_mim * 2.0 * inv_v / H);
  for (int c = 0; c < layout.num_classes(); ++c) {
    const core::ClassLayout& cl = layout.cls(c);
    ClassBuffers& cb = buf[c];
    const std::vector<Dense>& mlp = nets[c].mim;
    const int nc = cl.count, rows = V * nc;
    MIXTURE_CHECK(mlp[0].in == in_m);
    cb.mi.resize(static_cast<size_t>(rows) * in_m);
    cb.mim_others.assign(nc, {});
    for (int a = 0; a < nc; ++a) {
      const int i = cl.first_agent + a;
      cb.mim_others[a] = sh.mim[c][a];
      for (int v = 0; v < V; ++v) {
        float* dst = &cb.mi[(static_cast<size_t>(v) * nc + a) * in_m];
        for (int j : cb.mim_others[a]) {
          const int A = layout.num_logits(j);
          std::memcpy(dst, &lg[static_cast<size_t>(v) * TL + layout.logit_offset(j)], sizeof(float) * A);
          std::memcpy(dst + A, &z[(static_cast<size_t>(v) * N + j) * H], sizeof(float) * H);
          dst += A + H;
        }
        std::memcpy(dst, &lg[static_cast<size_t>(v) * TL + layout.logit_offset(i)],
                    sizeof(float) * layout.num_logits(i));
      }
    }
    cb.m1.resize(static_cast<size_t>(rows) * H);
    cb.m2.resize(cb.m1.size());
    cb.zh.resize(cb.m1.size());
    mlp[0].Forward(rows, cb.mi.data(), cb.m1.data());
    Relu(cb.m1);
    mlp[1].Forward(rows, cb.m1.data(), cb.m2.data());
    Relu(cb.m2);
    mlp[2].Forward(rows, cb.m2.data(), cb.zh.data());
    losses->mim += lambda_mim * MimError(c, V, g_scale) * inv_v / H;
  }
}

void FusedPpo::State::CriticForward(const FusedBatch& b, int V, const Shared& sh, double inv_v, FusedLosses* losses) {
  const int N = n, H = h, TL = team_logits;
  // Critic: V_i = MLP([o_j, onehot_j] of the others, permuted; o_i). Its gradient stays in
  // the critic.
  onehot.assign(static_cast<size_t>(V) * TL, 0.0f);
  for (int v = 0; v < V; ++v) OneHotRow(layout, b.actions, b.messages, src[v], &onehot[static_cast<size_t>(v) * TL]);
  ObservationNonzeros(layout, b.obs, src.data(), V, &obs_nz);
  for (int c = 0; c < layout.num_classes(); ++c) {
    const core::ClassLayout& cl = layout.cls(c);
    ClassBuffers& cb = buf[c];
    const std::vector<Dense>& mlp = nets[c].critic;
    const int nc = cl.count, rows = V * nc;
    CriticInputs(b, V, sh, c);
    cb.c1.resize(static_cast<size_t>(rows) * H);
    cb.c2.resize(cb.c1.size());
    cb.val.resize(rows);
    if (cb.ci_sparse) {
      mlp[0].ForwardSparse(cb.ci_nz, cb.c1.data());
    } else {
      mlp[0].Forward(rows, cb.ci.data(), cb.c1.data());
    }
    Relu(cb.c1);
    mlp[1].Forward(rows, cb.c1.data(), cb.c2.data());
    Relu(cb.c2);
    mlp[2].Forward(rows, cb.c2.data(), cb.val.data());
    cb.dval.resize(rows);
    const float g_scale = static_cast<float>(value_coef * 2.0 * inv_v);
    for (int v = 0; v < V; ++v) {
      for (int a = 0; a < nc; ++a) {
        const size_t q = static_cast<size_t>(v) * nc + a;
        const float d = cb.val[q] - b.targets[static_cast<int64_t>(src[v]) * N + cl.first_agent + a];
        losses->value += static_cast<double>(d) * d * inv_v;
        cb.dval[q] = g_scale * d;
      }
    }
  }
}

void FusedPpo::State::CriticInputs(const FusedBatch& b, int V, const Shared& sh, int c) {
  const int F = f, TL = team_logits;
  const core::ClassLayout& cl = layout.cls(c);
  ClassBuffers& cb = buf[c];
  const int nc = cl.count, in_c = nets[c].critic[0].in;
  // The rows as nonzeros (observations are mostly zero, the actions one-hot); dense only when
  // that does not pay.
  cb.ci_nz.Clear(in_c);
  for (int v = 0; v < V; ++v) {
    for (int a = 0; a < nc; ++a) {
      AppendCriticInput(layout, sh.critic[c][a], cl.first_agent + a, obs_nz, v, b.actions, b.messages, src[v], &cb.ci_nz);
      cb.ci_nz.EndRow();
    }
  }
  cb.ci_sparse = cb.ci_nz.Density() <= kernels::kSparseMaxDensity;
  if (cb.ci_sparse) return;
  cb.ci.resize(static_cast<size_t>(V) * nc * in_c);
  for (int a = 0; a < nc; ++a) {
    const int i = cl.first_agent + a;
    const std::vector<int>& others = sh.critic[c][a];
    for (int v = 0; v < V; ++v) {
      CriticInputRow(layout, others, i, b.obs + static_cast<int64_t>(src[v]) * F, &onehot[static_cast<size_t>(v) * TL],
                     &cb.ci[(static_cast<size_t>(v) * nc + a) * in_c]);
    }
  }
}

void FusedPpo::State::LogProbGrad(const FusedBatch& b, int v, int i, int64_t row, float g_lp) {
  const int N = n, TL = team_logits;
  const int o = layout.logit_offset(i);
  const int na = layout.cls(layout.agent_class(i)).num_actions;
  float* d = &dlg[static_cast<size_t>(v) * TL + o];
  const float* p = &buf[0].prob[static_cast<size_t>(v) * TL + o];
  const int act = static_cast<int>(b.actions[row * N + i]);
  for (int x = 0; x < na; ++x) d[k + x] = g_lp * ((x == act ? 1.0f : 0.0f) - p[k + x]);
  if (k > 0) {
    const int msg = static_cast<int>(b.messages[row * N + i]);
    for (int x = 0; x < k; ++x) d[x] = g_lp * ((x == msg ? 1.0f : 0.0f) - p[x]);
  }
}

double FusedPpo::State::MimError(int c, int V, float g_scale) {
  const core::ClassLayout& cl = layout.cls(c);
  ClassBuffers& cb = buf[c];
  const int N = n, H = h, nc = cl.count;
  cb.dzh.resize(cb.zh.size());
  double sq = 0.0;
  for (int v = 0; v < V; ++v) {
    for (int a = 0; a < nc; ++a) {
      const size_t q = static_cast<size_t>(v) * nc + a;
      const float* target = &z[(static_cast<size_t>(v) * N + cl.first_agent + a) * H];
      float* dtarget = &dz[(static_cast<size_t>(v) * N + cl.first_agent + a) * H];
      for (int j = 0; j < H; ++j) {
        const float d = cb.zh[q * H + j] - target[j];
        sq += static_cast<double>(d) * d;
        cb.dzh[q * H + j] = g_scale * d;
        if (!detach_target) dtarget[j] -= g_scale * d;
      }
    }
  }
  return sq;
}

}  // namespace mixture::learner
