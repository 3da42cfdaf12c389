// FusedPpo::State's backward pass (learner/fused_ppo.h): the critic, the MLP reverse model,
// the heads, the encoder and GRU (back-propagation through time); the forward pass and the
// set-up are learner/fused_ppo.cc, the attention parts learner/fused_ppo_attention.cc.
#include "learner/fused_ppo.h"

#include <algorithm>
#include <cstring>
#include <vector>

#include "common/logging.h"
#include "model/fused_layers.h"
#include "learner/fused_ppo_state.h"
#include "kernels/gru_gates.h"
#include "kernels/vector_ops.h"

namespace mixture::learner {
using namespace model::fused_kernels;  // NOLINT(build/namespaces)
using fused_ppo_detail::ClassBuffers;

void FusedPpo::State::Backward(int V) {
  if (!bc_mode) {
    CriticBackward(V);  // independent of the policy
    if (mim) MlpMimBackward(V);
    if (attention_mim) AttentionMimBackward(V);
  }
  HeadsBackward(V);
  if (attention_comm) CommBackward(V);
  EncoderGruBackward(V);
}

void FusedPpo::State::CriticBackward(int V) {
  const int H = h;
  // Critic (independent of the policy).
  for (int c = 0; c < layout.num_classes(); ++c) {
    ClassBuffers& cb = buf[c];
    const std::vector<Dense>& mlp = nets[c].critic;
    const int rows = V * layout.cls(c).count;
    cb.dc2.resize(static_cast<size_t>(rows) * H);
    cb.dc1.resize(cb.dc2.size());
    mlp[2].Backward(rows, cb.c2.data(), cb.dval.data(), cb.dc2.data());
    ReluBackward(cb.c2, cb.dc2);
    mlp[1].Backward(rows, cb.c1.data(), cb.dc2.data(), cb.dc1.data());
    ReluBackward(cb.c1, cb.dc1);
    if (cb.ci_sparse) {
      mlp[0].BackwardSparse(cb.ci_nz, cb.dc1.data());
    } else {
      mlp[0].Backward(rows, cb.ci.data(), cb.dc1.data(), nullptr);
    }
  }
}

void FusedPpo::State::MlpMimBackward(int V) {
  const int N = n, H = h, TL = team_logits;
  // MIM reverse model -> logits and embeddings.
  const int in_m = TL + (N - 1) * H;
  for (int c = 0; c < layout.num_classes(); ++c) {
    const core::ClassLayout& cl = layout.cls(c);
    ClassBuffers& cb = buf[c];
    const std::vector<Dense>& mlp = nets[c].mim;
    const int nc = cl.count, rows = V * nc;
    cb.dm2.resize(static_cast<size_t>(rows) * H);
    cb.dm1.resize(cb.dm2.size());
    cb.dmi.resize(static_cast<size_t>(rows) * in_m);
    mlp[2].Backward(rows, cb.m2.data(), cb.dzh.data(), cb.dm2.data());
    ReluBackward(cb.m2, cb.dm2);
    mlp[1].Backward(rows, cb.m1.data(), cb.dm2.data(), cb.dm1.data());
    ReluBackward(cb.m1, cb.dm1);
    mlp[0].Backward(rows, cb.mi.data(), cb.dm1.data(), cb.dmi.data());
    for (int a = 0; a < nc; ++a) {
      const int i = cl.first_agent + a;
      for (int v = 0; v < V; ++v) {
        const float* g = &cb.dmi[(static_cast<size_t>(v) * nc + a) * in_m];
        for (int j : cb.mim_others[a]) {
          const int A = layout.num_logits(j);
          float* dl = &dlg[static_cast<size_t>(v) * TL + layout.logit_offset(j)];
          for (int x = 0; x < A; ++x) dl[x] += g[x];
          float* dzz = &dz[(static_cast<size_t>(v) * N + j) * H];
          for (int x = 0; x < H; ++x) dzz[x] += g[A + x];
          g += A + H;
        }
        float* dl = &dlg[static_cast<size_t>(v) * TL + layout.logit_offset(i)];
        for (int x = 0; x < layout.num_logits(i); ++x) dl[x] += g[x];
      }
    }
  }
}

void FusedPpo::State::HeadsBackward(int V) {
  const int N = n, H = h, TL = team_logits;
  // Heads -> embeddings (or the attention output).
  if (attention_comm) dyc.assign(static_cast<size_t>(V) * N * H, 0.0f);
  std::vector<float>& head_grad = attention_comm ? dyc : dz;
  for (int c = 0; c < layout.num_classes(); ++c) {
    const core::ClassLayout& cl = layout.cls(c);
    ClassBuffers& cb = buf[c];
    const int nc = cl.count, A = cl.num_logits, rows = V * nc, hin = nets[c].head.in;
    cb.dlg.resize(static_cast<size_t>(rows) * A);
    for (int v = 0; v < V; ++v) {
      std::memcpy(&cb.dlg[static_cast<size_t>(v) * nc * A], &dlg[static_cast<size_t>(v) * TL + cl.logit_offset],
                  sizeof(float) * nc * A);
    }
    cb.dhi.resize(static_cast<size_t>(rows) * hin);
    nets[c].head.Backward(rows, cb.hi.data(), cb.dlg.data(), cb.dhi.data());
    for (int a = 0; a < nc; ++a) {
      std::vector<int> slots = cb.head_others[a];
      slots.push_back(cl.first_agent + a);
      for (int v = 0; v < V; ++v) {
        const float* g = &cb.dhi[(static_cast<size_t>(v) * nc + a) * hin];
        for (size_t s = 0; s < slots.size(); ++s) {
          float* dzz = &head_grad[(static_cast<size_t>(v) * N + slots[s]) * H];
          for (int x = 0; x < H; ++x) dzz[x] += g[s * H + x];
        }
      }
    }
  }
}

void FusedPpo::State::EncoderGruBackward(int V) {
  const int N = n, H = h;
  const int L = static_cast<int>(nt.size());
  // GRU (back through time over the running segments) and encoder, per class.
  for (int c = 0; c < layout.num_classes(); ++c) {
    const core::ClassLayout& cl = layout.cls(c);
    const ClassNets& net = nets[c];
    ClassBuffers& cb = buf[c];
    const int nc = cl.count, rows = V * nc;
    cb.dy.resize(static_cast<size_t>(rows) * H);
    for (int v = 0; v < V; ++v) {
      std::memcpy(&cb.dy[static_cast<size_t>(v) * nc * H], &dz[(static_cast<size_t>(v) * N + cl.first_agent) * H],
                  sizeof(float) * nc * H);
    }
    cb.dgi.resize(static_cast<size_t>(rows) * 3 * H);
    cb.dgh.resize(cb.dgi.size());
    cb.carry.assign(static_cast<size_t>(nt[0]) * nc * H, 0.0f);
    cb.next.resize(cb.carry.size());
    int last = 0;
    while (last + 1 < L && nt[last + 1] > 0) ++last;
    int carried = 0;  // rows of `carry` holding the gradient from step t + 1
    for (int t = last; t >= 0; --t) {
      const int q0 = off[t] * nc, cnt = nt[t] * nc;
      GruGatesBackward(cb, q0, cnt, carried);
      if (t > 0) {
        Gemm(false, false, cnt, H, 3 * H, 1.0f, &cb.dgh[static_cast<size_t>(q0) * 3 * H], 3 * H, net.w_hh.w(), H,
             1.0f, cb.next.data(), H);
        std::swap(cb.carry, cb.next);
        carried = cnt;
      }
    }
    Gemm(true, false, 3 * H, H, rows, 1.0f, cb.dgh.data(), 3 * H, cb.hprev.data(), H, 1.0f, net.w_hh.g(), H);
    Gemm(true, false, 3 * H, H, rows, 1.0f, cb.dgi.data(), 3 * H, cb.enc.data(), H, 1.0f, net.w_ih.g(), H);
    // The bias gradients: dgi and dgh are equal in the r and z blocks (the gates' arguments
    // add both products), so those sums are taken once.
    cb.dbias.resize(static_cast<size_t>(3) * H);
    kernels::ColumnSums(rows, 3 * H, cb.dgi.data(), 3 * H, cb.dbias.data());
    float* db_ih = net.b_ih.g();
    float* db_hh = net.b_hh.g();
    for (int x = 0; x < 3 * H; ++x) db_ih[x] += cb.dbias[x];
    for (int x = 0; x < 2 * H; ++x) db_hh[x] += cb.dbias[x];
    kernels::AddColumnSums(rows, H, cb.dgh.data() + 2 * H, 3 * H, db_hh + 2 * H);
    cb.denc.resize(static_cast<size_t>(rows) * H);
    Gemm(false, false, rows, H, 3 * H, 1.0f, cb.dgi.data(), 3 * H, net.w_ih.w(), H, 0.0f, cb.denc.data(), H);
    ReluBackward(cb.enc, cb.denc);
    if (cb.xin_sparse) {
      net.encoder.BackwardSparse(cb.xin_nz, cb.denc.data());
    } else {
      net.encoder.Backward(rows, cb.xin.data(), cb.denc.data(), nullptr);
    }
  }
}

// The gate gradients of one step block: dh = dy (+ the carry from step t + 1 in its first
// `carried` rows) -> dgi, dgh, and next = dh * z (the carry's part that skips the products).
void FusedPpo::State::GruGatesBackward(ClassBuffers& cb, int q0, int cnt, int carried) {
  const int H = h;
  const size_t e0 = static_cast<size_t>(q0) * H;
  cb.dh.resize(static_cast<size_t>(cnt) * H);
  Eigen::Map<RowArray> dh(cb.dh.data(), cnt, H);
  dh = Eigen::Map<const RowArray>(&cb.dy[e0], cnt, H);
  if (carried > 0) dh.topRows(carried) += Eigen::Map<const RowArray>(cb.carry.data(), carried, H);
  const size_t g0 = e0 * 3;
  kernels::GruGatesBackward(cnt, H, cb.dh.data(), &cb.r[e0], &cb.z[e0], &cb.n[e0], &cb.hprev[e0], &cb.gh[g0],
                            &cb.dgi[g0], &cb.dgh[g0], cb.next.data());
}

}  // namespace mixture::learner
