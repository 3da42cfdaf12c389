// Internal to the fused PPO pass (learner/fused_ppo.cc, fused_ppo_backward.cc,
// fused_ppo_attention.cc, fused_ppo_threads.cc): one worker's state: the tracked parameters with
// its own gradient buffers, and the working buffers of one minibatch. Includes <torch/torch.h>
// (through fused_kernels.h): those files only.
#pragma once

#include <cstdint>
#include <vector>

#include "model/critic.h"
#include "model/fused_layers.h"
#include "learner/fused_ppo.h"
#include "model/layers.h"
#include "model/team_policy.h"

namespace mixture::learner {

namespace fused_ppo_detail {

// Per-class working buffers, resized per minibatch (they keep their capacity).
struct ClassBuffers {
  std::vector<float> xin, enc, gi, gh, hprev, r, z, n, y;  // encoder + GRU
  kernels::SparseRows xin_nz;  // the encoder's input rows as nonzeros; xin only when !xin_sparse
  bool xin_sparse = false;
  std::vector<float> w_hh_t;                               // W_hh^T [H, 3H] for the steps
  std::vector<float> hi, lg, prob, dlg, dhi;               // head
  std::vector<float> mi, m1, m2, zh, dzh, dm2, dm1, dmi;   // MIM reverse model
  std::vector<float> ci, c1, c2, val, dval, dc2, dc1;      // critic
  kernels::SparseRows ci_nz;  // the critic's input rows as nonzeros; ci only when !ci_sparse
  bool ci_sparse = false;
  std::vector<float> dy, dgi, dgh, denc, carry, next, dh, dbias;  // backward of GRU + encoder
  // Attention reverse model (medium / hard): tokens of this class's agents and, as target
  // class, its reverse attention over all tokens plus each agent's query token.
  // qk: the queries with the keys folded in, tbar: the weighted token sums (fused_ppo_attention.cc).
  std::vector<float> tin, tok, qt, qq, qk, w, tbar, mixed, dmixed, dtbar, dqk, dq, dqt, dtok, dtin;
  std::vector<std::vector<int>> head_others, mim_others, critic_others;  // per agent of class
};

}  // namespace fused_ppo_detail

struct FusedPpo::State {
  model::TeamPolicy& policy;
  model::Critic& critic;
  const core::TeamLayout& layout;
  bool fully_connected = false;
  bool attention_comm = false;
  bool mim = false;            // MLP reverse model
  bool attention_mim = false;  // attention reverse model
  bool include_self = true;
  bool detach_target = false;
  bool layer_norm = true;              // the attention communication's LayerNorm
  bool gru_bias_first = false;         // gi / gh start from b_ih / b_hh (BiasRows), H <= kBiasFirstMaxIn
  int comm_heads = 2, reverse_heads = 2;  // heads of the communication / reverse attention
  double lambda_mim = 0, clip = 0, value_coef = 0;
  int n = 0, f = 0, h = 0, k = 0, team_logits = 0;

  struct ClassNets {
    model::fused_kernels::Dense encoder, head;
    model::fused_kernels::Param w_ih, w_hh, b_ih, b_hh;
    std::vector<model::fused_kernels::Dense> critic, mim;
    model::fused_kernels::Dense embed, decode;     // attention reverse model: E_c, D_c
    model::fused_kernels::Param ra_in_w, ra_in_b;  // RA_c in_proj [3H, H], [3H]
    model::fused_kernels::Dense ra_out;            // RA_c out_proj
  };
  // Attention communication (§5.5): MHA in_proj / out_proj, LayerNorm.
  model::fused_kernels::Param comm_in_w, comm_in_b, ln_w, ln_b;
  model::fused_kernels::Dense comm_out, projection;  // projection: the reverse model's shared P
  double ln_eps = 1e-5;
  model::fused_kernels::CommBuffers comm;  // forward of the attention comm
  std::vector<float> dyc, dxr, dco, dmix, dqkv;  // and its backward
  std::vector<float> tokens, dtokens;  // attention reverse model: all tokens [V, N, H]
  std::vector<ClassNets> nets;
  std::vector<model::fused_kernels::Param> params;
  std::vector<fused_ppo_detail::ClassBuffers> buf;

  // Minibatch-wide buffers: segment order, rows, team-wide embeddings / logits.
  std::vector<int> len, order, nt, off;
  std::vector<int64_t> src;  // row in the batch arrays of each computed step
  std::vector<float> z, dz, lg, dlg, lp, onehot;
  kernels::SparseRows obs_nz;  // every agent's observation at each computed step (the critic's)

  State(model::TeamPolicy& p, model::Critic& c) : policy(p), critic(c), layout(p.layout()) {}

  model::fused_kernels::Param Track(const torch::Tensor& t) {
    MIXTURE_CHECK(t.scalar_type() == torch::kFloat && t.is_contiguous() && t.device().is_cpu());
    model::fused_kernels::Param p{t, torch::zeros_like(t)};
    params.push_back(p);
    return p;
  }
  model::fused_kernels::Dense TrackLinear(torch::nn::Linear& l) {
    model::fused_kernels::Dense d;
    d.weight = Track(l->weight);
    d.bias = Track(l->bias);
    d.out = static_cast<int>(l->weight.size(0));
    d.in = static_cast<int>(l->weight.size(1));
    return d;
  }
  std::vector<model::fused_kernels::Dense> TrackMlp(model::Mlp& mlp) {
    std::vector<model::fused_kernels::Dense> out;
    for (torch::nn::Linear l : mlp->layers()) out.push_back(TrackLinear(l));
    return out;
  }

  // BC pass (RunBc): only the policy, loss -bc_weight * sum_i masked mean log pi(demo action).
  bool bc_mode = false;
  double bc_weight = 0;
  // What every part of a minibatch split over threads shares with the others: the loss
  // normaliser (the whole minibatch's computed steps), the advantage statistics and the
  // permutation draws, [class][agent of the class].
  struct Shared {
    int total_v = 0;
    std::vector<double> adv_mean, adv_scale;
    std::vector<std::vector<std::vector<int>>> head, mim, critic;
  };
  FusedLosses Run(const FusedBatch& b);
  FusedLosses RunBc(const FusedBatch& b, double weight, float* final_hidden);
  void ZeroGradients();  // every tracked parameter's gradient buffer to 0
  FusedLosses Pass(const FusedBatch& b);  // forward + backward, gradients accumulated
  // Segment lengths, longest-first order, running segments per step and the rows of the
  // computed steps; returns their count V.
  int Prepare(const FusedBatch& b);
  // Per agent mean and 1 / (std + 1e-8) of the advantages over the prepared steps.
  void AdvantageStats(const FusedBatch& b, Shared* sh) const;
  // The permuter draws of one pass (heads, then MIM, then critic; BC draws the heads only).
  void Draw(Shared* sh);
  // Forward + backward of the prepared batch with `sh`, gradients accumulated; timed.
  FusedLosses Compute(const FusedBatch& b, int V, const Shared& sh);
  // Each segment's GRU state after its last step -> out [B, N, H] (after a BC Compute).
  void FinalHidden(const FusedBatch& b, float* out) const;
  // The pass in steps: Forward = encoder + GRU, communication, heads, log-probabilities with
  // the PPO surrogate (or the BC likelihood), reverse model, critic; Backward the reverse.
  void Forward(const FusedBatch& b, int V, const Shared& sh, FusedLosses* losses);
  void EncoderGruForward(const FusedBatch& b, int V);
  // Class c's GRU over the steps (rows = its V * count rows; gi holds x W_ih^T): gh, the
  // gates and y, from each segment's start state.
  void GruStepsForward(const FusedBatch& b, int c, int rows);
  void HeadsForward(int V, const Shared& sh);
  void PolicyLossForward(const FusedBatch& b, int V, const Shared& sh, double inv_v, FusedLosses* losses);
  // Each computed step's log-probability of its action (+ message) into lp, softmaxes into prob.
  void LogProbs(const FusedBatch& b, int V);
  void MlpMimForward(int V, const Shared& sh, double inv_v, FusedLosses* losses);
  void CriticForward(const FusedBatch& b, int V, const Shared& sh, double inv_v, FusedLosses* losses);
  // Class c's critic inputs [o_j, onehot_j of the others, permuted; o_i] into its ci buffer.
  void CriticInputs(const FusedBatch& b, int V, const Shared& sh, int c);
  void Backward(int V);
  void CriticBackward(int V);
  void MlpMimBackward(int V);
  void HeadsBackward(int V);
  void EncoderGruBackward(int V);
  void GruGatesForward(fused_ppo_detail::ClassBuffers& cb, const ClassNets& net, int q0, int cnt);
  void GruGatesBackward(fused_ppo_detail::ClassBuffers& cb, int q0, int cnt, int carried);
  void CommForward(int V);
  void CommBackward(int V);  // dyc -> dz
  // Its stages: LayerNorm + residual (dyc -> dxr, dz; without the LayerNorm dxr = dyc), the
  // attention (dmix -> dqkv).
  void CommNormBackward(int V);
  void CommAttentionBackward(int V);
  // Class c's reverse-model error: sum of (z_hat - z)^2 over its agents' computed steps;
  // d/dz_hat = g_scale * (z_hat - z) into dzh, minus that into dz unless the target is detached.
  double MimError(int c, int V, float g_scale);
  // dlg of agent i at computed step v (batch row `row`) = g_lp * (onehot - softmax), for the
  // action part and, with comm, the message part; prob holds the softmaxes.
  void LogProbGrad(const FusedBatch& b, int v, int i, int64_t row, float g_lp);
  void AttentionMimForward(int V, double inv_v, FusedLosses* losses);
  void AttentionMimBackward(int V);
  // Their stages: every agent's token (E_c), class c's projections (its query token's query
  // and, folded into it, the keys), its attention from the query token (the weighted token sums
  // and the values), and the backward of each.
  void MimTokensForward(int V);
  void MimProjectionsForward(int c, int V);
  void MimAttendForward(int c, int V);
  void MimAttendBackward(int c, int V);
  void MimProjectionsBackward(int c, int V);
  void MimTokensBackward(int V);
};

}  // namespace mixture::learner
