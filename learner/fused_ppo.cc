#include "learner/fused_ppo.h"

#include <chrono>
#include <numeric>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>
#include <vector>

#include "common/logging.h"
#include "learner/fused_kernels.h"
#include "learner/helper_thread.h"
#include "learner/critic.h"
#include "learner/reverse_models.h"
#include "learner/team_policy.h"
#include "learner/trainer_config.h"

namespace mixture::learner {
using namespace fused_kernels;  // NOLINT(build/namespaces)
namespace {

// Per-class working buffers, resized per minibatch (they keep their capacity).
struct ClassBuffers {
  std::vector<float> xin, enc, gi, gh, hprev, r, z, n, y;  // encoder + GRU
  std::vector<float> hi, lg, prob, dlg, dhi;               // head
  std::vector<float> mi, m1, m2, zh, dzh, dm2, dm1, dmi;   // MIM reverse model
  std::vector<float> ci, c1, c2, val, dval, dc2, dc1;      // critic
  std::vector<float> dy, dgi, dgh, denc, carry, next, dh, dan;  // backward of GRU + encoder
  // Attention reverse model (medium / hard): tokens of this class's agents and, as target
  // class, its reverse attention over all tokens plus each agent's query token.
  std::vector<float> tin, tok, kv, qt, qq, own, w, mixed, mo, dmo, dmixed, dq, dkv, down, dqt, dtok, dtin;
  std::vector<std::vector<int>> head_others, mim_others, critic_others;  // per agent of class
};

}  // namespace

struct FusedPpo::State {
  TeamPolicy& policy;
  Critic& critic;
  const TeamLayout& layout;
  bool fully_connected = false;
  bool attention_comm = false;
  bool mim = false;            // MLP reverse model
  bool attention_mim = false;  // attention reverse model
  bool include_self = true;
  bool detach_target = false;
  double lambda_mim = 0, clip = 0, value_coef = 0;
  int n = 0, f = 0, h = 0, k = 0, team_logits = 0;

  struct ClassNets {
    Dense encoder, head;
    Param w_ih, w_hh, b_ih, b_hh;
    std::vector<Dense> critic, mim;
    Dense embed, decode;             // attention reverse model: E_c, D_c
    Param ra_in_w, ra_in_b;          // RA_c in_proj [3H, H], [3H]
    Dense ra_out;                    // RA_c out_proj
  };
  // Attention communication (§5.5): MHA in_proj / out_proj, LayerNorm.
  Param comm_in_w, comm_in_b, ln_w, ln_b;
  Dense comm_out, projection;  // projection: the reverse model's shared P
  double ln_eps = 1e-5;
  CommBuffers comm;                                   // forward of the attention comm
  std::vector<float> dyc, dxr, dco, dmix, dqkv;       // and its backward
  std::vector<float> tokens, dtokens;  // attention reverse model: all tokens [V, N, H]
  std::vector<ClassNets> nets;
  std::vector<Param> params;
  std::vector<ClassBuffers> buf;

  // Minibatch-wide buffers: segment order, rows, team-wide embeddings / logits.
  std::vector<int> len, order, nt, off;
  std::vector<int64_t> src;  // row in the batch arrays of each computed step
  std::vector<float> z, dz, lg, dlg, lp, onehot;

  State(TeamPolicy& p, Critic& c) : policy(p), critic(c), layout(p.layout()) {}

  Param Track(const torch::Tensor& t) {
    MIXTURE_CHECK(t.scalar_type() == torch::kFloat && t.is_contiguous() && t.device().is_cpu());
    Param p{t, torch::zeros_like(t)};
    params.push_back(p);
    return p;
  }
  Dense TrackLinear(torch::nn::Linear& l) {
    Dense d;
    d.weight = Track(l->weight);
    d.bias = Track(l->bias);
    d.out = static_cast<int>(l->weight.size(0));
    d.in = static_cast<int>(l->weight.size(1));
    return d;
  }
  std::vector<Dense> TrackMlp(Mlp& mlp) {
    std::vector<Dense> out;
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
  void Forward(const FusedBatch& b, int V, const Shared& sh, FusedLosses* losses);
  void Backward(int V);
  void CommForward(int V);
  void CommBackward(int V);  // dyc -> dz
  // Class c's reverse-model error: sum of (z_hat - z)^2 over its agents' computed steps;
  // d/dz_hat = g_scale * (z_hat - z) into dzh, minus that into dz unless the target is detached.
  double MimError(int c, int V, float g_scale);
  // dlg of agent i at computed step v (batch row `row`) = g_lp * (onehot - softmax), for the
  // action part and, with comm, the message part; prob holds the softmaxes.
  void LogProbGrad(const FusedBatch& b, int v, int i, int64_t row, float g_lp);
  void AttentionMimForward(int V, double inv_v, FusedLosses* losses);
  void AttentionMimBackward(int V);
};

bool FusedPpo::Supports(const TrainerConfig& config) {
  // Every model; the combined trainer's BC term stays with LibTorch (Learner adds its gradient),
  // so only quirk Q3 (which needs the PPO forward's final hidden state) is left out.
  const bool bc_in_step = config.combined && config.bc_weight > 0;
  return config.fused_update && config.method != Method::kBcDc &&
         !(bc_in_step && config.q3_bc_hidden_from_ppo);
}

namespace {
// Tracks every parameter of the policy and the critic in `s` (with its own gradient buffers).
void InitState(FusedPpo::State& s, const TrainerConfig& config) {
  TeamPolicy& policy = s.policy;
  Critic& critic = s.critic;
  const TeamLayout& layout = s.layout;
  s.fully_connected = config.model.comm == CommKind::kFullyConnected;
  s.attention_comm = config.model.comm == CommKind::kAttention;
  s.mim = config.model.mim == MimKind::kMlp;
  s.attention_mim = config.model.mim == MimKind::kAttention;
  s.include_self = config.model.mim_include_self;
  s.detach_target = config.model.mim_detach_target;
  s.lambda_mim = config.model.lambda_mim;
  s.clip = config.clip;
  s.value_coef = config.value_coef;
  s.n = layout.num_agents();
  s.f = layout.team_obs_size();
  s.h = config.model.hidden;
  s.k = layout.comm_size();
  s.team_logits = layout.team_logits();
  MIXTURE_CHECK(!s.mim || policy.mlp_reverse_model() != nullptr);
  MIXTURE_CHECK(!s.attention_mim || policy.attention_reverse_model() != nullptr);
  if (s.attention_comm) {
    MultiHeadAttention& mha = policy.comm_attention();
    s.comm_in_w = s.Track(mha->in_proj_weight);
    s.comm_in_b = s.Track(mha->in_proj_bias);
    s.comm_out = s.TrackLinear(mha->out_proj);
    s.ln_w = s.Track(policy.comm_norm()->weight);
    s.ln_b = s.Track(policy.comm_norm()->bias);
    s.ln_eps = policy.comm_norm()->options.eps();
  }
  if (s.attention_mim) s.projection = s.TrackLinear(policy.attention_reverse_model()->projection());
  for (int c = 0; c < layout.num_classes(); ++c) {
    FusedPpo::State::ClassNets net;
    net.encoder = s.TrackLinear(policy.encoder(c));
    auto gru = policy.gru(c)->named_parameters();
    net.w_ih = s.Track(gru["weight_ih_l0"]);
    net.w_hh = s.Track(gru["weight_hh_l0"]);
    net.b_ih = s.Track(gru["bias_ih_l0"]);
    net.b_hh = s.Track(gru["bias_hh_l0"]);
    net.head = s.TrackLinear(policy.head(c));
    net.critic = s.TrackMlp(critic.mlp(c));
    MIXTURE_CHECK(net.critic.size() == 3 && net.critic.back().out == 1);
    if (s.mim) {
      net.mim = s.TrackMlp(policy.mlp_reverse_model()->mlp(c));
      MIXTURE_CHECK(net.mim.size() == 3 && net.mim.back().out == s.h);
    }
    if (s.attention_mim) {
      AttentionReverseModel& rm = *policy.attention_reverse_model();
      net.embed = s.TrackLinear(rm.embed(c));
      net.decode = s.TrackLinear(rm.decode(c));
      net.ra_in_w = s.Track(rm.attention(c)->in_proj_weight);
      net.ra_in_b = s.Track(rm.attention(c)->in_proj_bias);
      net.ra_out = s.TrackLinear(rm.attention(c)->out_proj);
    }
    s.nets.push_back(std::move(net));
  }
  // Every parameter of the policy and the critic must be covered (so none keeps a stale
  // gradient that the clip or Adam would see).
  int64_t covered = 0, total = 0;
  for (const Param& p : s.params) covered += p.value.numel();
  for (const auto& p : policy.parameters()) total += p.numel();
  for (const auto& p : critic.parameters()) total += p.numel();
  MIXTURE_CHECK(covered == total);
  s.buf.resize(layout.num_classes());
}
}  // namespace

// A minibatch split over threads: worker 0 runs on the caller and writes the parameters' .grad
// buffers; worker w > 0 runs on helper w - 1 into its own buffers, added to worker 0's after.
struct FusedPpo::Workers {
  std::vector<State*> states;               // [0] = FusedPpo::s_
  std::vector<std::unique_ptr<State>> owned;  // the others
  std::vector<std::unique_ptr<HelperThread>> helpers;
  struct Part {
    std::vector<int> segments;  // of the whole minibatch, longest first
    std::vector<int64_t> rows, lengths, h0_rows;
    std::vector<float> final_hidden;
    FusedBatch batch;
    FusedLosses losses;
  };
  std::vector<Part> parts;

  FusedLosses Run(const FusedBatch& b, bool bc, double weight, float* final_hidden);
};

FusedPpo::FusedPpo(TeamPolicy& policy, Critic& critic, const TrainerConfig& config)
    : s_(std::make_unique<State>(policy, critic)) {
  MIXTURE_CHECK(Supports(config));
  InitState(*s_, config);
  if (config.update_threads > 1) {
    w_ = std::make_unique<Workers>();
    w_->states.push_back(s_.get());
    for (int w = 1; w < config.update_threads; ++w) {
      w_->owned.push_back(std::make_unique<State>(policy, critic));
      InitState(*w_->owned.back(), config);
      w_->states.push_back(w_->owned.back().get());
      w_->helpers.push_back(std::make_unique<HelperThread>());
    }
    w_->parts.resize(config.update_threads);
  }
}

FusedPpo::~FusedPpo() = default;

int FusedPpo::threads() const { return w_ ? static_cast<int>(w_->states.size()) : 1; }

void FusedPpo::RunOnThreads(const std::function<void(int part, int parts)>& fn) {
  const int parts = threads();
  for (int w = 1; w < parts; ++w) w_->helpers[w - 1]->Post([&fn, w, parts] { fn(w, parts); });
  fn(0, parts);
  for (int w = 1; w < parts; ++w) w_->helpers[w - 1]->Wait();
}

FusedLosses FusedPpo::Workers::Run(const FusedBatch& b, bool bc, double weight, float* final_hidden) {
  State& lead = *states[0];
  const int W = static_cast<int>(states.size()), N = lead.n, H = lead.h;
  lead.bc_mode = bc;
  lead.bc_weight = weight;
  // The whole minibatch's steps, advantage statistics and draws, as one pass would take them.
  const int V = lead.Prepare(b);
  State::Shared sh;
  if (V > 0) {
    sh.total_v = V;
    if (!bc) lead.AdvantageStats(b, &sh);
    lead.Draw(&sh);
  }
  // Segments to workers, longest first, each to the one with the fewest steps so far.
  std::vector<int64_t> load(W, 0);
  for (Part& part : parts) part.segments.clear();
  for (int bb : lead.order) {
    const int w = static_cast<int>(std::min_element(load.begin(), load.end()) - load.begin());
    parts[w].segments.push_back(bb);
    load[w] += lead.len[bb];
  }
  const int64_t B = b.B;
  for (Part& part : parts) {
    const int64_t nb = static_cast<int64_t>(part.segments.size());
    int64_t nl = 0;
    for (int bb : part.segments) nl = std::max<int64_t>(nl, lead.len[bb]);
    part.rows.resize(nl * nb);
    part.lengths.resize(nb);
    part.h0_rows.resize(nb);
    for (int64_t j = 0; j < nb; ++j) {
      const int bb = part.segments[j];
      part.lengths[j] = lead.len[bb];
      part.h0_rows[j] = b.h0_rows != nullptr ? b.h0_rows[bb] : bb;
      for (int64_t t = 0; t < nl; ++t) {
        const int64_t cell = t * B + bb;
        part.rows[t * nb + j] = b.rows != nullptr ? b.rows[cell] : cell;
      }
    }
    part.batch = b;
    part.batch.L = nl;
    part.batch.B = nb;
    part.batch.mask = nullptr;
    part.batch.rows = part.rows.data();
    part.batch.lengths = part.lengths.data();
    part.batch.h0_rows = part.h0_rows.data();
    if (bc) part.final_hidden.resize(static_cast<size_t>(nb) * N * H);
  }
  const auto start = std::chrono::steady_clock::now();
  auto work = [&](int w) {
    State& st = w == 0 ? lead : *states[w];
    // Worker 0 replaces the .grad buffers (PPO) or adds to them (BC); the others start at 0.
    if (w > 0 || !bc) {
      for (Param& p : st.params) std::memset(p.g(), 0, sizeof(float) * p.grad.numel());
    }
    st.bc_mode = bc;
    st.bc_weight = weight;
    Part& part = parts[w];
    part.losses = st.Compute(part.batch, st.Prepare(part.batch), sh);
    if (bc) st.FinalHidden(part.batch, part.final_hidden.data());
  };
  for (int w = 1; w < W; ++w) helpers[w - 1]->Post([&work, w] { work(w); });
  work(0);
  for (auto& helper : helpers) helper->Wait();
  for (int w = 1; w < W; ++w) {
    for (size_t q = 0; q < lead.params.size(); ++q) {
      const Param& mine = states[w]->params[q];
      const int64_t count = mine.grad.numel();
      Eigen::Map<Eigen::ArrayXf>(lead.params[q].g(), count) += Eigen::Map<const Eigen::ArrayXf>(mine.g(), count);
    }
  }
  for (Param& p : lead.params) p.value.mutable_grad() = p.grad;
  if (bc) {
    for (const Part& part : parts) {
      for (size_t j = 0; j < part.segments.size(); ++j) {
        std::memcpy(final_hidden + static_cast<size_t>(part.segments[j]) * N * H, &part.final_hidden[j * N * H],
                    sizeof(float) * N * H);
      }
    }
  }
  lead.bc_mode = false;
  FusedLosses losses;
  for (const Part& part : parts) {
    losses.policy += part.losses.policy;
    losses.value += part.losses.value;
    losses.mim += part.losses.mim;
  }
  // The caller's share of the time; waiting for the others and the sum count as backward.
  losses.forward_seconds = parts[0].losses.forward_seconds;
  losses.backward_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() - losses.forward_seconds;
  return losses;
}

void FusedPpo::Values(int64_t rows, const float* obs, const int64_t* actions,
                      const int64_t* messages, float* values) {
  const RunOnThreadsFn on_threads = [this](const std::function<void(int, int)>& fn) { RunOnThreads(fn); };
  FusedCriticValues(s_->critic, rows, obs, actions, messages, values, threads() > 1 ? &on_threads : nullptr);
}

FusedLosses FusedPpo::Run(const FusedBatch& batch) {
  if (w_) return w_->Run(batch, false, 0.0, nullptr);
  return s_->Run(batch);
}

FusedLosses FusedPpo::RunBc(const FusedBatch& batch, double weight, float* final_hidden) {
  if (w_) return w_->Run(batch, true, weight, final_hidden);
  const FusedLosses losses = s_->RunBc(batch, weight, final_hidden);
  for (Param& p : s_->params) p.value.mutable_grad() = p.grad;
  return losses;
}

FusedLosses FusedPpo::State::Run(const FusedBatch& b) {
  for (Param& p : params) std::memset(p.g(), 0, sizeof(float) * p.grad.numel());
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
    const ClassLayout& cl = layout.cls(c);
    sh->head[c].assign(cl.count, {});
    if (!fully_connected) continue;
    for (int a = 0; a < cl.count; ++a) sh->head[c][a] = policy.head_permuter().DrawOthers(cl.first_agent + a);
  }
  if (bc_mode) return;
  for (int c = 0; c < C && mim; ++c) {
    const ClassLayout& cl = layout.cls(c);
    for (int a = 0; a < cl.count; ++a) {
      sh->mim[c].push_back(policy.mlp_reverse_model()->permuter().DrawOthers(cl.first_agent + a));
    }
  }
  for (int c = 0; c < C; ++c) {
    const ClassLayout& cl = layout.cls(c);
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
  const int L = static_cast<int>(b.L), N = n, F = f, H = h, TL = team_logits;
  auto h0_row = [&b](int segment) -> int64_t { return b.h0_rows != nullptr ? b.h0_rows[segment] : segment; };
  z.assign(static_cast<size_t>(V) * N * H, 0.0f);
  lg.assign(static_cast<size_t>(V) * TL, 0.0f);
  lp.assign(static_cast<size_t>(V) * N, 0.0f);
  // Encoder + GRU per class.
  for (int c = 0; c < layout.num_classes(); ++c) {
    const ClassLayout& cl = layout.cls(c);
    const ClassNets& net = nets[c];
    ClassBuffers& cb = buf[c];
    const int nc = cl.count, O = cl.obs_size, rows = V * nc;
    cb.xin.resize(static_cast<size_t>(rows) * O);
    for (int v = 0; v < V; ++v) {
      std::memcpy(&cb.xin[static_cast<size_t>(v) * nc * O], b.obs + static_cast<int64_t>(src[v]) * F + cl.obs_offset,
                  sizeof(float) * nc * O);
    }
    cb.enc.resize(static_cast<size_t>(rows) * H);
    net.encoder.Forward(rows, cb.xin.data(), cb.enc.data());
    Relu(cb.enc);
    cb.gi.resize(static_cast<size_t>(rows) * 3 * H);
    Gemm(false, true, rows, 3 * H, H, 1.0f, cb.enc.data(), H, net.w_ih.w(), H, 0.0f, cb.gi.data(), 3 * H);
    cb.gh.resize(cb.gi.size());
    cb.hprev.resize(static_cast<size_t>(rows) * H);
    cb.r.resize(cb.hprev.size());
    cb.z.resize(cb.hprev.size());
    cb.n.resize(cb.hprev.size());
    cb.y.resize(cb.hprev.size());
    const float* bih = net.b_ih.w();
    const float* bhh = net.b_hh.w();
    for (int t = 0; t < L && nt[t] > 0; ++t) {
      const int q0 = off[t] * nc, cnt = nt[t] * nc;
      float* hp = &cb.hprev[static_cast<size_t>(q0) * H];
      if (t == 0) {
        for (int j = 0; j < nt[0]; ++j) {
          std::memcpy(hp + static_cast<size_t>(j) * nc * H,
                      b.h0 + (h0_row(order[j]) * N + cl.first_agent) * H, sizeof(float) * nc * H);
        }
      } else {
        std::memcpy(hp, &cb.y[static_cast<size_t>(off[t - 1]) * nc * H], sizeof(float) * cnt * H);
      }
      float* gh = &cb.gh[static_cast<size_t>(q0) * 3 * H];
      Gemm(false, true, cnt, 3 * H, H, 1.0f, hp, H, net.w_hh.w(), H, 0.0f, gh, 3 * H);
      // Gates of the whole step block at once (Eigen's vectorised exp / tanh).
      Eigen::Map<RowArray> gi(&cb.gi[static_cast<size_t>(q0) * 3 * H], cnt, 3 * H);
      Eigen::Map<RowArray> ghm(gh, cnt, 3 * H);
      gi.rowwise() += Eigen::Map<const Eigen::Array<float, 1, Eigen::Dynamic>>(bih, 3 * H);
      ghm.rowwise() += Eigen::Map<const Eigen::Array<float, 1, Eigen::Dynamic>>(bhh, 3 * H);
      const size_t e0 = static_cast<size_t>(q0) * H;
      Eigen::Map<RowArray> r(&cb.r[e0], cnt, H), u(&cb.z[e0], cnt, H), nn(&cb.n[e0], cnt, H);
      Eigen::Map<RowArray> y(&cb.y[e0], cnt, H);
      const Eigen::Map<const RowArray> hprev(hp, cnt, H);
      r = 1.0f / (1.0f + (-(gi.leftCols(H) + ghm.leftCols(H))).exp());
      u = 1.0f / (1.0f + (-(gi.middleCols(H, H) + ghm.middleCols(H, H))).exp());
      nn = (gi.rightCols(H) + r * ghm.rightCols(H)).tanh();
      y = (1.0f - u) * nn + u * hprev;
    }
    for (int v = 0; v < V; ++v) {
      std::memcpy(&z[(static_cast<size_t>(v) * N + cl.first_agent) * H], &cb.y[static_cast<size_t>(v) * nc * H],
                  sizeof(float) * nc * H);
    }
  }
  if (attention_comm) CommForward(V);
  // Heads: fully-connected inputs [z_j of the other agents, permuted; z_i], z_i, or the
  // attention output y_i.
  const std::vector<float>& head_src = attention_comm ? comm.y : z;
  for (int c = 0; c < layout.num_classes(); ++c) {
    const ClassLayout& cl = layout.cls(c);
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
  // Log-probabilities (message part + action part), PPO clipped surrogate.
  dlg.assign(lg.size(), 0.0f);
  const float lo = static_cast<float>(1.0 - clip), hi = static_cast<float>(1.0 + clip);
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
      const ClassLayout& cl = layout.cls(layout.agent_class(i));
      const int o = layout.logit_offset(i);
      const float* l = &lg[static_cast<size_t>(v) * TL + o];
      float* p = &prob[static_cast<size_t>(v) * TL + o];
      float value = log_softmax_pick(l + k, p + k, cl.num_actions, static_cast<int>(b.actions[row * N + i]));
      if (k > 0) value += log_softmax_pick(l, p, k, static_cast<int>(b.messages[row * N + i]));
      lp[static_cast<size_t>(v) * N + i] = value;
    }
  }
  const double inv_v = 1.0 / sh.total_v;  // the whole minibatch's steps, also when split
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
  // MIM reverse model: z_hat_i = MLP([logits_j, z_j] of the others, permuted; logits_i).
  if (mim) {
    const int in_m = TL + (N - 1) * H;
    const float g_scale = static_cast<float>(lambda_mim * 2.0 * inv_v / H);
    for (int c = 0; c < layout.num_classes(); ++c) {
      const ClassLayout& cl = layout.cls(c);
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
  if (attention_mim) AttentionMimForward(V, inv_v, losses);
  // Critic: V_i = MLP([o_j, onehot_j] of the others, permuted; o_i). Its gradient stays in
  // the critic.
  onehot.assign(static_cast<size_t>(V) * TL, 0.0f);
  for (int v = 0; v < V; ++v) {
    const int64_t row = src[v];
    for (int i = 0; i < N; ++i) {
      float* oh = &onehot[static_cast<size_t>(v) * TL + layout.logit_offset(i)];
      oh[k + b.actions[row * N + i]] = 1.0f;
      if (k > 0) oh[b.messages[row * N + i]] = 1.0f;
    }
  }
  for (int c = 0; c < layout.num_classes(); ++c) {
    const ClassLayout& cl = layout.cls(c);
    ClassBuffers& cb = buf[c];
    const std::vector<Dense>& mlp = nets[c].critic;
    const int nc = cl.count, rows = V * nc, in_c = mlp[0].in;
    cb.ci.resize(static_cast<size_t>(rows) * in_c);
    for (int a = 0; a < nc; ++a) {
      const int i = cl.first_agent + a;
      const std::vector<int>& others = sh.critic[c][a];
      for (int v = 0; v < V; ++v) {
        const float* obs = b.obs + static_cast<int64_t>(src[v]) * F;
        float* dst = &cb.ci[(static_cast<size_t>(v) * nc + a) * in_c];
        for (int j : others) {
          const int O = layout.obs_size(j), A = layout.num_logits(j);
          std::memcpy(dst, obs + layout.obs_offset(j), sizeof(float) * O);
          std::memcpy(dst + O, &onehot[static_cast<size_t>(v) * TL + layout.logit_offset(j)], sizeof(float) * A);
          dst += O + A;
        }
        std::memcpy(dst, obs + layout.obs_offset(i), sizeof(float) * layout.obs_size(i));
      }
    }
    cb.c1.resize(static_cast<size_t>(rows) * H);
    cb.c2.resize(cb.c1.size());
    cb.val.resize(rows);
    mlp[0].Forward(rows, cb.ci.data(), cb.c1.data());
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


void FusedPpo::State::CommForward(int V) {
  CommForwardPass(V, n, h, z.data(), comm_in_w.w(), comm_in_b.w(), comm_out, ln_w.w(), ln_b.w(), ln_eps, comm);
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
  const ClassLayout& cl = layout.cls(c);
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

void FusedPpo::State::CommBackward(int V) {
  const int N = n, H = h, R = V * N, heads = 2, d = H / heads;
  const float scale = static_cast<float>(1.0 / std::sqrt(static_cast<double>(d)));
  const float* gamma = ln_w.w();
  float* dgamma = ln_w.g();
  float* dbeta = ln_b.g();
  dxr.resize(static_cast<size_t>(R) * H);
  std::vector<float> dxh(H);
  for (int r = 0; r < R; ++r) {
    const float* dy = &dyc[static_cast<size_t>(r) * H];
    const float* xh = &comm.xhat[static_cast<size_t>(r) * H];
    double m1 = 0.0, m2 = 0.0;
    for (int x = 0; x < H; ++x) {
      dxh[x] = dy[x] * gamma[x];
      dgamma[x] += dy[x] * xh[x];
      dbeta[x] += dy[x];
      m1 += dxh[x];
      m2 += dxh[x] * xh[x];
    }
    m1 /= H;
    m2 /= H;
    float* out = &dxr[static_cast<size_t>(r) * H];
    float* dzr = &dz[static_cast<size_t>(r) * H];
    for (int x = 0; x < H; ++x) {
      out[x] = static_cast<float>(comm.rstd[r] * (dxh[x] - m1 - xh[x] * m2));
      dzr[x] += out[x];  // residual
    }
  }
  dco = dxr;
  ReluBackward(comm.co, dco);  // co > 0 where ReLU passed
  dmix.resize(static_cast<size_t>(R) * H);
  comm_out.Backward(R, comm.mix.data(), dco.data(), dmix.data());
  dqkv.assign(static_cast<size_t>(R) * 3 * H, 0.0f);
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
          float dot = 0.0f;
          for (int x = 0; x < d; ++x) {
            dot += dm[x] * vv[x];
            dvv[x] += row[j] * dm[x];
          }
          da[j] = dot;
          weighted += row[j] * dot;
        }
        const float* q = base + i * 3 * H + hd * d;
        float* dq = dbase + i * 3 * H + hd * d;
        for (int j = 0; j < N; ++j) {
          const float ds = row[j] * (da[j] - weighted) * scale;
          const float* kk = base + j * 3 * H + H + hd * d;
          float* dk = dbase + j * 3 * H + H + hd * d;
          for (int x = 0; x < d; ++x) {
            dq[x] += ds * kk[x];
            dk[x] += ds * q[x];
          }
        }
      }
    }
  }
  Gemm(true, false, 3 * H, H, R, 1.0f, dqkv.data(), 3 * H, z.data(), H, 1.0f, comm_in_w.g(), H);
  Eigen::Map<Eigen::Array<float, 1, Eigen::Dynamic>>(comm_in_b.g(), 3 * H) +=
      Eigen::Map<const RowArray>(dqkv.data(), R, 3 * H).colwise().sum();
  Gemm(false, false, R, H, 3 * H, 1.0f, dqkv.data(), 3 * H, comm_in_w.w(), H, 1.0f, dz.data(), H);
}

// FullAttentionMIMAgents (§5.6): tokens ReLU(E_c([logits_j, z_j])) of all agents, per target
// agent a query token ReLU(D_c(logits_i)) last; RA_c attends from the last token only;
// z_hat_i = P(ReLU(out)).
void FusedPpo::State::AttentionMimForward(int V, double inv_v, FusedLosses* losses) {
  const int N = n, H = h, TL = team_logits, heads = 2, d = H / heads;
  const float scale = static_cast<float>(1.0 / std::sqrt(static_cast<double>(d)));
  tokens.resize(static_cast<size_t>(V) * N * H);
  for (int c = 0; c < layout.num_classes(); ++c) {
    const ClassLayout& cl = layout.cls(c);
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
  const float g_scale = static_cast<float>(lambda_mim * 2.0 * inv_v / H);
  for (int c = 0; c < layout.num_classes(); ++c) {
    const ClassLayout& cl = layout.cls(c);
    ClassBuffers& cb = buf[c];
    const ClassNets& net = nets[c];
    const int nc = cl.count, rows = V * nc;
    const float* w_in = net.ra_in_w.w();
    const float* b_in = net.ra_in_b.w();
    const auto bias = [](std::vector<float>& x, int rows_, int cols, const float* b) {
      Eigen::Map<RowArray>(x.data(), rows_, cols).rowwise() +=
          Eigen::Map<const Eigen::Array<float, 1, Eigen::Dynamic>>(b, cols);
    };
    cb.kv.resize(static_cast<size_t>(V) * N * 2 * H);
    Gemm(false, true, V * N, 2 * H, H, 1.0f, tokens.data(), H, w_in + H * H, H, 0.0f, cb.kv.data(), 2 * H);
    bias(cb.kv, V * N, 2 * H, b_in + H);
    cb.qt.resize(static_cast<size_t>(rows) * H);
    net.decode.Forward(rows, cb.lg.data(), cb.qt.data());
    Relu(cb.qt);
    cb.qq.resize(static_cast<size_t>(rows) * H);
    Gemm(false, true, rows, H, H, 1.0f, cb.qt.data(), H, w_in, H, 0.0f, cb.qq.data(), H);
    bias(cb.qq, rows, H, b_in);
    cb.own.resize(static_cast<size_t>(rows) * 2 * H);
    Gemm(false, true, rows, 2 * H, H, 1.0f, cb.qt.data(), H, w_in + H * H, H, 0.0f, cb.own.data(), 2 * H);
    bias(cb.own, rows, 2 * H, b_in + H);
    cb.w.resize(static_cast<size_t>(rows) * heads * (N + 1));
    cb.mixed.assign(static_cast<size_t>(rows) * H, 0.0f);
    for (int v = 0; v < V; ++v) {
      for (int a = 0; a < nc; ++a) {
        const int i = cl.first_agent + a;
        const size_t q = static_cast<size_t>(v) * nc + a;
        for (int hd = 0; hd < heads; ++hd) {
          const float* qv = &cb.qq[q * H + hd * d];
          float* wts = &cb.w[(q * heads + hd) * (N + 1)];
          float mx = -std::numeric_limits<float>::infinity();
          for (int j = 0; j <= N; ++j) {
            if (j < N && !include_self && j == i) {
              wts[j] = -std::numeric_limits<float>::infinity();
              continue;
            }
            const float* kk = j < N ? &cb.kv[(static_cast<size_t>(v) * N + j) * 2 * H + hd * d] : &cb.own[q * 2 * H + hd * d];
            float dot = 0.0f;
            for (int x = 0; x < d; ++x) dot += qv[x] * kk[x];
            wts[j] = dot * scale;
            mx = std::max(mx, wts[j]);
          }
          float sum = 0.0f;
          for (int j = 0; j <= N; ++j) sum += (wts[j] = std::exp(wts[j] - mx));
          float* out = &cb.mixed[q * H + hd * d];
          for (int j = 0; j <= N; ++j) {
            wts[j] /= sum;
            const float* vv = j < N ? &cb.kv[(static_cast<size_t>(v) * N + j) * 2 * H + H + hd * d] : &cb.own[q * 2 * H + H + hd * d];
            for (int x = 0; x < d; ++x) out[x] += wts[j] * vv[x];
          }
        }
      }
    }
    cb.m1.resize(static_cast<size_t>(rows) * H);
    net.ra_out.Forward(rows, cb.mixed.data(), cb.m1.data());
    Relu(cb.m1);
    cb.zh.resize(cb.m1.size());
    projection.Forward(rows, cb.m1.data(), cb.zh.data());
    losses->mim += lambda_mim * MimError(c, V, g_scale) * inv_v / H;
  }
}

void FusedPpo::State::AttentionMimBackward(int V) {
  const int N = n, H = h, TL = team_logits, heads = 2, d = H / heads;
  const float scale = static_cast<float>(1.0 / std::sqrt(static_cast<double>(d)));
  dtokens.assign(static_cast<size_t>(V) * N * H, 0.0f);
  std::vector<float> dw(N + 1);
  for (int c = 0; c < layout.num_classes(); ++c) {
    const ClassLayout& cl = layout.cls(c);
    ClassBuffers& cb = buf[c];
    const ClassNets& net = nets[c];
    const int nc = cl.count, rows = V * nc, A = cl.num_logits;
    cb.dm1.resize(static_cast<size_t>(rows) * H);
    projection.Backward(rows, cb.m1.data(), cb.dzh.data(), cb.dm1.data());
    ReluBackward(cb.m1, cb.dm1);
    cb.dmixed.resize(static_cast<size_t>(rows) * H);
    net.ra_out.Backward(rows, cb.mixed.data(), cb.dm1.data(), cb.dmixed.data());
    cb.dq.assign(static_cast<size_t>(rows) * H, 0.0f);
    cb.dkv.assign(static_cast<size_t>(V) * N * 2 * H, 0.0f);
    cb.down.assign(static_cast<size_t>(rows) * 2 * H, 0.0f);
    for (int v = 0; v < V; ++v) {
      for (int a = 0; a < nc; ++a) {
        const size_t q = static_cast<size_t>(v) * nc + a;
        for (int hd = 0; hd < heads; ++hd) {
          const float* wts = &cb.w[(q * heads + hd) * (N + 1)];
          const float* dm = &cb.dmixed[q * H + hd * d];
          float weighted = 0.0f;
          for (int j = 0; j <= N; ++j) {
            const float* vv = j < N ? &cb.kv[(static_cast<size_t>(v) * N + j) * 2 * H + H + hd * d] : &cb.own[q * 2 * H + H + hd * d];
            float* dvv = j < N ? &cb.dkv[(static_cast<size_t>(v) * N + j) * 2 * H + H + hd * d] : &cb.down[q * 2 * H + H + hd * d];
            float dot = 0.0f;
            for (int x = 0; x < d; ++x) {
              dot += dm[x] * vv[x];
              dvv[x] += wts[j] * dm[x];
            }
            dw[j] = dot;
            weighted += wts[j] * dot;
          }
          const float* qv = &cb.qq[q * H + hd * d];
          float* dqv = &cb.dq[q * H + hd * d];
          for (int j = 0; j <= N; ++j) {
            if (wts[j] == 0.0f) continue;
            const float ds = wts[j] * (dw[j] - weighted) * scale;
            const float* kk = j < N ? &cb.kv[(static_cast<size_t>(v) * N + j) * 2 * H + hd * d] : &cb.own[q * 2 * H + hd * d];
            float* dk = j < N ? &cb.dkv[(static_cast<size_t>(v) * N + j) * 2 * H + hd * d] : &cb.down[q * 2 * H + hd * d];
            for (int x = 0; x < d; ++x) {
              dqv[x] += ds * kk[x];
              dk[x] += ds * qv[x];
            }
          }
        }
      }
    }
    const float* w_in = net.ra_in_w.w();
    float* dw_in = net.ra_in_w.g();
    float* db_in = net.ra_in_b.g();
    Gemm(true, false, H, H, rows, 1.0f, cb.dq.data(), H, cb.qt.data(), H, 1.0f, dw_in, H);
    Gemm(true, false, 2 * H, H, V * N, 1.0f, cb.dkv.data(), 2 * H, tokens.data(), H, 1.0f, dw_in + H * H, H);
    Gemm(true, false, 2 * H, H, rows, 1.0f, cb.down.data(), 2 * H, cb.qt.data(), H, 1.0f, dw_in + H * H, H);
    Eigen::Map<Eigen::Array<float, 1, Eigen::Dynamic>>(db_in, H) += Eigen::Map<const RowArray>(cb.dq.data(), rows, H).colwise().sum();
    Eigen::Map<Eigen::Array<float, 1, Eigen::Dynamic>>(db_in + H, 2 * H) +=
        Eigen::Map<const RowArray>(cb.dkv.data(), V * N, 2 * H).colwise().sum() +
        Eigen::Map<const RowArray>(cb.down.data(), rows, 2 * H).colwise().sum();
    cb.dqt.resize(static_cast<size_t>(rows) * H);
    Gemm(false, false, rows, H, H, 1.0f, cb.dq.data(), H, w_in, H, 0.0f, cb.dqt.data(), H);
    Gemm(false, false, rows, H, 2 * H, 1.0f, cb.down.data(), 2 * H, w_in + H * H, H, 1.0f, cb.dqt.data(), H);
    Gemm(false, false, V * N, H, 2 * H, 1.0f, cb.dkv.data(), 2 * H, w_in + H * H, H, 1.0f, dtokens.data(), H);
    ReluBackward(cb.qt, cb.dqt);
    cb.dtin.resize(static_cast<size_t>(rows) * A);
    net.decode.Backward(rows, cb.lg.data(), cb.dqt.data(), cb.dtin.data());
    for (int v = 0; v < V; ++v) {
      float* dl = &dlg[static_cast<size_t>(v) * TL + cl.logit_offset];
      const float* g = &cb.dtin[static_cast<size_t>(v) * nc * A];
      for (int x = 0; x < nc * A; ++x) dl[x] += g[x];
    }
  }
  for (int c = 0; c < layout.num_classes(); ++c) {
    const ClassLayout& cl = layout.cls(c);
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

void FusedPpo::State::Backward(int V) {
  const int N = n, H = h, TL = team_logits;
  // Critic (independent of the policy).
  for (int c = 0; c < layout.num_classes() && !bc_mode; ++c) {
    ClassBuffers& cb = buf[c];
    const std::vector<Dense>& mlp = nets[c].critic;
    const int rows = V * layout.cls(c).count;
    cb.dc2.resize(static_cast<size_t>(rows) * H);
    cb.dc1.resize(cb.dc2.size());
    mlp[2].Backward(rows, cb.c2.data(), cb.dval.data(), cb.dc2.data());
    ReluBackward(cb.c2, cb.dc2);
    mlp[1].Backward(rows, cb.c1.data(), cb.dc2.data(), cb.dc1.data());
    ReluBackward(cb.c1, cb.dc1);
    mlp[0].Backward(rows, cb.ci.data(), cb.dc1.data(), nullptr);
  }
  // MIM reverse model -> logits and embeddings.
  if (mim && !bc_mode) {
    const int in_m = TL + (N - 1) * H;
    for (int c = 0; c < layout.num_classes(); ++c) {
      const ClassLayout& cl = layout.cls(c);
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
  if (attention_mim && !bc_mode) AttentionMimBackward(V);
  // Heads -> embeddings (or the attention output).
  if (attention_comm) dyc.assign(static_cast<size_t>(V) * N * H, 0.0f);
  std::vector<float>& head_grad = attention_comm ? dyc : dz;
  for (int c = 0; c < layout.num_classes(); ++c) {
    const ClassLayout& cl = layout.cls(c);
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
  if (attention_comm) CommBackward(V);
  // GRU (back through time over the running segments) and encoder, per class.
  const int L = static_cast<int>(nt.size());
  for (int c = 0; c < layout.num_classes(); ++c) {
    const ClassLayout& cl = layout.cls(c);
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
      {
        // The step block's gate gradients at once (rows q0 .. q0 + cnt).
        const size_t e0 = static_cast<size_t>(q0) * H;
        cb.dh.resize(static_cast<size_t>(cnt) * H);
        cb.dan.resize(cb.dh.size());
        Eigen::Map<RowArray> dh(cb.dh.data(), cnt, H), dan(cb.dan.data(), cnt, H);
        dh = Eigen::Map<const RowArray>(&cb.dy[e0], cnt, H);
        if (carried > 0) dh.topRows(carried) += Eigen::Map<const RowArray>(cb.carry.data(), carried, H);
        const Eigen::Map<const RowArray> r(&cb.r[e0], cnt, H), u(&cb.z[e0], cnt, H), nn(&cb.n[e0], cnt, H);
        const Eigen::Map<const RowArray> hq(&cb.hprev[e0], cnt, H);
        const Eigen::Map<const RowArray> gh(&cb.gh[static_cast<size_t>(q0) * 3 * H], cnt, 3 * H);
        Eigen::Map<RowArray> dgi(&cb.dgi[static_cast<size_t>(q0) * 3 * H], cnt, 3 * H);
        Eigen::Map<RowArray> dgh(&cb.dgh[static_cast<size_t>(q0) * 3 * H], cnt, 3 * H);
        dan = dh * (1.0f - u) * (1.0f - nn * nn);
        dgi.middleCols(H, H) = dh * (hq - nn) * u * (1.0f - u);
        dgi.leftCols(H) = dan * gh.rightCols(H) * r * (1.0f - r);
        dgi.rightCols(H) = dan;
        dgh.leftCols(2 * H) = dgi.leftCols(2 * H);
        dgh.rightCols(H) = dan * r;
        Eigen::Map<RowArray>(cb.next.data(), cnt, H) = dh * u;
      }
      if (t > 0) {
        Gemm(false, false, cnt, H, 3 * H, 1.0f, &cb.dgh[static_cast<size_t>(q0) * 3 * H], 3 * H, net.w_hh.w(), H,
             1.0f, cb.next.data(), H);
        std::swap(cb.carry, cb.next);
        carried = cnt;
      }
    }
    Gemm(true, false, 3 * H, H, rows, 1.0f, cb.dgh.data(), 3 * H, cb.hprev.data(), H, 1.0f, net.w_hh.g(), H);
    Gemm(true, false, 3 * H, H, rows, 1.0f, cb.dgi.data(), 3 * H, cb.enc.data(), H, 1.0f, net.w_ih.g(), H);
    Eigen::Map<Eigen::Array<float, 1, Eigen::Dynamic>>(net.b_ih.g(), 3 * H) +=
        Eigen::Map<const RowArray>(cb.dgi.data(), rows, 3 * H).colwise().sum();
    Eigen::Map<Eigen::Array<float, 1, Eigen::Dynamic>>(net.b_hh.g(), 3 * H) +=
        Eigen::Map<const RowArray>(cb.dgh.data(), rows, 3 * H).colwise().sum();
    cb.denc.resize(static_cast<size_t>(rows) * H);
    Gemm(false, false, rows, H, 3 * H, 1.0f, cb.dgi.data(), 3 * H, net.w_ih.w(), H, 0.0f, cb.denc.data(), H);
    ReluBackward(cb.enc, cb.denc);
    net.encoder.Backward(rows, cb.xin.data(), cb.denc.data(), nullptr);
  }
}

}  // namespace mixture::learner
