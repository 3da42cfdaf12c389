// FusedPpo's set-up and its split of a minibatch over threads (learner/fused_ppo.h); the pass
// itself is learner/fused_ppo.cc and fused_ppo_backward.cc.
#include "learner/fused_ppo.h"

#include <algorithm>
#include <chrono>
#include <cstring>
#include <memory>
#include <vector>

#include "common/logging.h"
#include "learner/adam_step.h"
#include "model/critic.h"
#include "learner/fused_ppo_state.h"
#include "kernels/helper_thread.h"
#include "model/reverse_models.h"
#include "model/team_policy.h"
#include "core/trainer_config.h"

namespace mixture::learner {
using model::fused_kernels::Dense;
using model::fused_kernels::Param;

bool FusedPpo::Supports(const core::TrainerConfig& config) {
  // Every model, the combined trainer's BC term and BC+DC's epochs (RunBc); left out is quirk
  // Q3 with BC in the PPO step (its BC segments start from the PPO forward's final state).
  const bool bc_in_step = config.method != core::Method::kBcDc && config.combined && config.bc_weight > 0;
  return config.fused_update && !(bc_in_step && config.q3_bc_hidden_from_ppo);
}

namespace {
// Class c's modules: encoder, GRU, head, critic MLP and the reverse model's per-class parts.
FusedPpo::State::ClassNets TrackClass(FusedPpo::State& s, int c) {
  FusedPpo::State::ClassNets net;
  model::TeamPolicy& policy = s.policy;
  net.encoder = s.TrackLinear(policy.encoder(c));
  auto gru = policy.gru(c)->named_parameters();
  net.w_ih = s.Track(gru["weight_ih_l0"]);
  net.w_hh = s.Track(gru["weight_hh_l0"]);
  net.b_ih = s.Track(gru["bias_ih_l0"]);
  net.b_hh = s.Track(gru["bias_hh_l0"]);
  net.head = s.TrackLinear(policy.head(c));
  net.critic = s.TrackMlp(s.critic.mlp(c));
  MIXTURE_CHECK(net.critic.size() == 3 && net.critic.back().out == 1);
  if (s.mim) {
    net.mim = s.TrackMlp(policy.mlp_reverse_model()->mlp(c));
    MIXTURE_CHECK(net.mim.size() == 3 && net.mim.back().out == s.h);
  }
  if (s.attention_mim) {
    model::AttentionReverseModel& rm = *policy.attention_reverse_model();
    net.embed = s.TrackLinear(rm.embed(c));
    net.decode = s.TrackLinear(rm.decode(c));
    net.ra_in_w = s.Track(rm.attention(c)->in_proj_weight);
    net.ra_in_b = s.Track(rm.attention(c)->in_proj_bias);
    net.ra_out = s.TrackLinear(rm.attention(c)->out_proj);
  }
  return net;
}

// Tracks every parameter of the policy and the critic in `s` (with its own gradient buffers).
void InitState(FusedPpo::State& s, const core::TrainerConfig& config) {
  model::TeamPolicy& policy = s.policy;
  const core::TeamLayout& layout = s.layout;
  s.fully_connected = config.model.comm == core::CommKind::kFullyConnected;
  s.attention_comm = config.model.comm == core::CommKind::kAttention;
  s.mim = config.model.mim == core::MimKind::kMlp;
  s.attention_mim = config.model.mim == core::MimKind::kAttention;
  s.include_self = config.model.mim_include_self;
  s.detach_target = config.model.mim_detach_target;
  s.layer_norm = config.model.comm_layer_norm;
  s.comm_heads = config.model.comm_heads;
  s.reverse_heads = config.model.reverse_heads;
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
    model::MultiHeadAttention& mha = policy.comm_attention();
    s.comm_in_w = s.Track(mha->in_proj_weight);
    s.comm_in_b = s.Track(mha->in_proj_bias);
    s.comm_out = s.TrackLinear(mha->out_proj);
    if (s.layer_norm) {
      s.ln_w = s.Track(policy.comm_norm()->weight);
      s.ln_b = s.Track(policy.comm_norm()->bias);
      s.ln_eps = policy.comm_norm()->options.eps();
    }
  }
  if (s.attention_mim) s.projection = s.TrackLinear(policy.attention_reverse_model()->projection());
  for (int c = 0; c < layout.num_classes(); ++c) s.nets.push_back(TrackClass(s, c));
  // Every parameter of the policy and the critic must be covered (so none keeps a stale
  // gradient that the clip or Adam would see).
  int64_t covered = 0, total = 0;
  for (const Param& p : s.params) covered += p.value.numel();
  for (const auto& p : policy.parameters()) total += p.numel();
  for (const auto& p : s.critic.parameters()) total += p.numel();
  MIXTURE_CHECK(covered == total);
  s.buf.resize(layout.num_classes());
}
}  // namespace

// A minibatch split over threads: worker 0 runs on the caller and writes the parameters' .grad
// buffers; worker w > 0 runs on helper w - 1 into its own buffers, added to worker 0's after.
struct FusedPpo::Workers {
  std::vector<State*> states;               // [0] = FusedPpo::s_
  std::vector<std::unique_ptr<State>> owned;  // the others
  std::vector<std::unique_ptr<kernels::HelperThread>> helpers;
  // Whether a minibatch's parts go to the helpers or all run here (kernels/helper_thread.h).
  kernels::SplitTimer split_timer;
  struct Part {
    std::vector<int> segments;  // of the whole minibatch, longest first
    std::vector<int64_t> rows, lengths, h0_rows;
    std::vector<float> final_hidden;
    FusedBatch batch;
    FusedLosses losses;
  };
  std::vector<Part> parts;
  bool pending = false;  // the helpers' buffers hold gradient not yet added to worker 0's

  FusedLosses Run(const FusedBatch& b, bool bc, double weight, float* final_hidden);
  // The parts' summed losses; with final_hidden, each BC segment's end state to its slot.
  FusedLosses Gather(float* final_hidden) const;
  // After states[0]->Prepare(b): the segments to parts, longest first, each to the part with
  // the fewest steps so far, and each part's sub-batch (rows, lengths, start states).
  void Split(const FusedBatch& b, bool bc);
};

FusedPpo::FusedPpo(model::TeamPolicy& policy, model::Critic& critic, const core::TrainerConfig& config)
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
      w_->helpers.push_back(std::make_unique<kernels::HelperThread>());
    }
    w_->parts.resize(config.update_threads);
  }
}

FusedPpo::~FusedPpo() = default;

int FusedPpo::threads() const { return w_ ? static_cast<int>(w_->states.size()) : 1; }

void FusedPpo::RunOnThreads(const std::function<void(int part, int parts)>& fn) {
  const int parts = threads();
  if (w_ == nullptr || !w_->split_timer.PrefersSplit()) {  // the helpers cannot run now: all here
    for (int w = 0; w < parts; ++w) fn(w, parts);
    return;
  }
  for (int w = 1; w < parts; ++w) w_->helpers[w - 1]->Post([&fn, w, parts] { fn(w, parts); });
  fn(0, parts);
  for (int w = 1; w < parts; ++w) w_->helpers[w - 1]->Wait();
}

void FusedPpo::Workers::Split(const FusedBatch& b, bool bc) {
  const State& lead = *states[0];
  // Segments to workers, longest first, each to the one with the fewest steps so far.
  std::vector<int64_t> load(parts.size(), 0);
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
    if (bc) part.final_hidden.resize(static_cast<size_t>(nb) * lead.n * lead.h);
  }
}

// Steps: the minibatch-wide statistics and draws on the caller; the segments to parts; every
// part's forward + backward on its thread into its own buffers (summed later by SumGradients);
// the parts' losses and BC end states gathered.
FusedLosses FusedPpo::Workers::Run(const FusedBatch& b, bool bc, double weight, float* final_hidden) {
  State& lead = *states[0];
  const int W = static_cast<int>(states.size());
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
  Split(b, bc);
  const auto start = std::chrono::steady_clock::now();
  // Worker 0 replaces the .grad buffers (PPO) or adds to them (BC); the others start at 0
  // unless they still hold this step's PPO gradient (BC after PPO, before SumGradients).
  const bool keep = bc && pending;
  auto work = [&](int w) {
    State& st = w == 0 ? lead : *states[w];
    if (w == 0 ? !bc : !keep) st.ZeroGradients();
    st.bc_mode = bc;
    st.bc_weight = weight;
    Part& part = parts[w];
    part.losses = st.Compute(part.batch, st.Prepare(part.batch), sh);
    if (bc) st.FinalHidden(part.batch, part.final_hidden.data());
  };
  const auto parts_start = std::chrono::steady_clock::now();
  if (split_timer.Split()) {
    for (int w = 1; w < W; ++w) helpers[w - 1]->Post([&work, w] { work(w); });
    work(0);
    for (auto& helper : helpers) helper->Wait();
  } else {
    for (int w = 0; w < W; ++w) work(w);
  }
  split_timer.Record(std::chrono::duration<double>(std::chrono::steady_clock::now() - parts_start).count());
  pending = true;
  for (Param& p : lead.params) p.value.mutable_grad() = p.grad;
  lead.bc_mode = false;
  FusedLosses losses = Gather(bc ? final_hidden : nullptr);
  // The caller's share of the time; waiting for the others counts as backward.
  losses.forward_seconds = parts[0].losses.forward_seconds;
  losses.backward_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() - losses.forward_seconds;
  return losses;
}

FusedLosses FusedPpo::Workers::Gather(float* final_hidden) const {
  const int N = states[0]->n, H = states[0]->h;
  FusedLosses losses;
  for (const Part& part : parts) {
    losses.policy += part.losses.policy;
    losses.value += part.losses.value;
    losses.mim += part.losses.mim;
    if (final_hidden == nullptr) continue;
    for (size_t j = 0; j < part.segments.size(); ++j) {
      std::memcpy(final_hidden + static_cast<size_t>(part.segments[j]) * N * H, &part.final_hidden[j * N * H],
                  sizeof(float) * N * H);
    }
  }
  return losses;
}

int64_t FusedPpo::tracked_elements() const {
  int64_t total = 0;
  for (const Param& p : s_->params) total += p.grad.numel();
  return total;
}

double FusedPpo::SumGradients() {
  const int64_t total = tracked_elements();
  auto share = [this, total](int part, int parts) {
    const std::vector<State*>* others = w_ && w_->pending ? &w_->states : nullptr;
    double sum = 0.0;
    int64_t start = 0;
    for (size_t q = 0; q < s_->params.size(); ++q) {
      const Param& p = s_->params[q];
      const int64_t count = p.grad.numel();
      const bool mine = InShare(start, total, part, parts);
      start += count;
      if (!mine) continue;
      Eigen::Map<Eigen::ArrayXf> g(p.g(), count);
      if (others != nullptr) {
        for (size_t w = 1; w < others->size(); ++w) g += Eigen::Map<const Eigen::ArrayXf>((*others)[w]->params[q].g(), count);
      }
      sum += g.matrix().squaredNorm();
    }
    return sum;
  };
  if (!w_) return share(0, 1);
  std::vector<double> sums(w_->states.size(), 0.0);
  RunOnThreads([&sums, &share](int part, int parts) { sums[part] = share(part, parts); });
  w_->pending = false;
  double sum = 0.0;
  for (double x : sums) sum += x;
  return sum;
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

void FusedPpo::State::ZeroGradients() {
  for (Param& p : params) std::memset(p.g(), 0, sizeof(float) * p.grad.numel());
}

void FusedPpo::ZeroGradients() { s_->ZeroGradients(); }

FusedLosses FusedPpo::RunBc(const FusedBatch& batch, double weight, float* final_hidden) {
  if (w_) return w_->Run(batch, true, weight, final_hidden);
  const FusedLosses losses = s_->RunBc(batch, weight, final_hidden);
  for (Param& p : s_->params) p.value.mutable_grad() = p.grad;
  return losses;
}

}  // namespace mixture::learner
