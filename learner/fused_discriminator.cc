// FusedDiscriminator and FusedCriticValues (learner/fused_ppo.h): the discriminator and the
// critic's values without LibTorch operators.
#include "learner/fused_ppo.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>
#include <vector>

#include "common/logging.h"
#include "model/fused_layers.h"
#include "model/critic.h"
#include "model/discriminator.h"

namespace mixture::learner {
using namespace model::fused_kernels;  // NOLINT(build/namespaces)
namespace {
constexpr int kMaxThreads = 64;  // the most update_threads allows
}  // namespace

namespace {
// The critic's values of team steps r0 .. r0 + R (R <= the chunk size of the buffers):
// per class, inputs [o_j, onehot_j of the others in `others` order; o_i], the 3-layer MLP.
struct CriticChunk {
  const core::TeamLayout& layout;
  const std::vector<std::vector<Dense>>& nets;
  const std::vector<std::vector<int>>& others;
  const float* obs;
  const int64_t* actions;
  const int64_t* messages;
  std::vector<float> onehot, in, h1, h2, out;
  kernels::SparseRows obs_nz, in_nz;

  void Run(int64_t r0, int R, float* values) {
    const int TL = layout.team_logits();
    onehot.assign(static_cast<size_t>(R) * TL, 0.0f);
    for (int v = 0; v < R; ++v) OneHotRow(layout, actions, messages, r0 + v, &onehot[static_cast<size_t>(v) * TL]);
    ObservationNonzeros(layout, obs + r0 * layout.team_obs_size(), nullptr, R, &obs_nz);
    for (int c = 0; c < layout.num_classes(); ++c) ClassValues(c, r0, R, values);
  }

  // Class c's first layer -> h1: over the inputs' nonzeros, or dense where they are not sparse.
  void FirstLayer(int c, int64_t r0, int R) {
    const int F = layout.team_obs_size(), TL = layout.team_logits();
    const core::ClassLayout& cl = layout.cls(c);
    const Dense& first = nets[c][0];
    const int nc = cl.count, n_rows = R * nc, in_c = first.in;
    in_nz.Clear(in_c);
    for (int v = 0; v < R; ++v) {
      for (int a = 0; a < nc; ++a) {
        const int i = cl.first_agent + a;
        AppendCriticInput(layout, others[i], i, obs_nz, v, actions, messages, r0 + v, &in_nz);
        in_nz.EndRow();
      }
    }
    if (in_nz.Density() <= kernels::kSparseMaxDensity) return first.ForwardSparse(in_nz, h1.data());
    in.resize(static_cast<size_t>(n_rows) * in_c);
    for (int a = 0; a < nc; ++a) {
      const int i = cl.first_agent + a;
      for (int v = 0; v < R; ++v) {
        CriticInputRow(layout, others[i], i, obs + (r0 + v) * F, &onehot[static_cast<size_t>(v) * TL],
                       &in[(static_cast<size_t>(v) * nc + a) * in_c]);
      }
    }
    first.Forward(n_rows, in.data(), h1.data());
  }

  void ClassValues(int c, int64_t r0, int R, float* values) {
    const int N = layout.num_agents();
    const core::ClassLayout& cl = layout.cls(c);
    const std::vector<Dense>& mlp = nets[c];
    const int nc = cl.count, n_rows = R * nc, H = mlp[0].out;
    h1.resize(static_cast<size_t>(n_rows) * H);
    h2.resize(h1.size());
    out.resize(n_rows);
    FirstLayer(c, r0, R);
    Relu(h1);
    mlp[1].Forward(n_rows, h1.data(), h2.data());
    Relu(h2);
    mlp[2].Forward(n_rows, h2.data(), out.data());
    for (int v = 0; v < R; ++v) {
      for (int a = 0; a < nc; ++a) values[(r0 + v) * N + cl.first_agent + a] = out[static_cast<size_t>(v) * nc + a];
    }
  }
};
}  // namespace

void FusedCriticValues(model::Critic& critic, int64_t rows, const float* obs, const int64_t* actions,
                       const int64_t* messages, float* values, const RunOnThreadsFn* threads) {
  torch::NoGradGuard no_grad;
  const core::TeamLayout& layout = critic.layout();
  // One permutation per target agent for the whole call, as Critic::Forward draws them.
  std::vector<std::vector<int>> others(layout.num_agents());
  std::vector<std::vector<Dense>> nets;
  for (int c = 0; c < layout.num_classes(); ++c) {
    const core::ClassLayout& cl = layout.cls(c);
    for (int i = cl.first_agent; i < cl.first_agent + cl.count; ++i) others[i] = critic.permuter().DrawOthers(i);
    nets.push_back(DenseLayers(critic.mlp(c)));
    MIXTURE_CHECK(nets.back().size() == 3 && nets.back().back().out == 1);
  }
  constexpr int64_t kChunk = 1024;  // team steps per pass (bounds the buffers)
  // Block b of kChunk rows goes to part b % parts.
  auto part_work = [&](int part, int parts) {
    CriticChunk chunk{layout, nets, others, obs, actions, messages, {}, {}, {}, {}, {}, {}, {}};
    for (int64_t r0 = static_cast<int64_t>(part) * kChunk; r0 < rows; r0 += static_cast<int64_t>(parts) * kChunk) {
      chunk.Run(r0, static_cast<int>(std::min(kChunk, rows - r0)), values);
    }
  };
  if (threads != nullptr) {
    (*threads)(part_work);
  } else {
    part_work(0, 1);
  }
}

struct FusedDiscriminator::State {
  model::Discriminator& d;
  const core::TeamLayout& layout;
  bool mixed = false;
  std::vector<std::vector<Dense>> nets;  // per class, 3 layers
  std::vector<Param> params;
  // The same layers with their own gradient buffers: the expert batch's backward when
  // Gradients is split over two threads (added to `params` after).
  std::vector<std::vector<Dense>> expert_nets;
  std::vector<Param> expert_params;
  // One pass (policy or expert batch): per class inputs and activations, team logits.
  struct Pass {
    std::vector<std::vector<float>> in, h1, h2, out, d2, d1;
    std::vector<float> onehot, logits;
    kernels::SparseRows obs_nz;               // every agent's observation per step
    std::vector<kernels::SparseRows> in_nz;   // per class: its inputs as nonzeros
    std::vector<char> sparse;                 // per class: in_nz used (else `in`)
  };
  Pass policy_pass, expert_pass;
  std::vector<Pass> reward_passes;  // one per thread of a split Rewards

  explicit State(model::Discriminator& disc) : d(disc), layout(disc.layout()) {}

  // Logits [count, N] of `steps` into pass.logits, activations kept in `pass`.
  // `order`: the mixed discriminator's permutation of the agents (empty for local ones).
  void Forward(const Steps& steps, const std::vector<int>& order, Pass& pass);
  // Class c's part of Forward: its inputs, MLP and logits.
  void ClassLogits(int c, const Steps& steps, const std::vector<int>& order, Pass& pass);
  // Class c's inputs as nonzeros into pass.in_nz[c]; whether they are sparse enough to use.
  bool SparseInputs(int c, const Steps& steps, const std::vector<int>& order, Pass& pass) const;
  // Class c's inputs as dense rows into pass.in[c].
  void DenseInputs(int c, const Steps& steps, const std::vector<int>& order, Pass& pass) const;
  std::vector<int> DrawOrder() { return mixed ? d.permuter().Draw() : std::vector<int>(); }
  // Backward of d loss / d logits `dlogits` [count, N] through `pass`, accumulated into the
  // gradient buffers of `layers` (nets or expert_nets).
  void Backward(int64_t count, Pass& pass, const std::vector<float>& dlogits,
                const std::vector<std::vector<Dense>>& layers);
  // d loss / d logits of one batch into `d` (policy: softplus(x), expert: softplus(-x), each
  // averaged over its logits); adds the batch's loss term and mean sigmoid to `st`.
  void LossGrad(const Pass& pass, bool expert, std::vector<float>* d, Stats* st) const;
};

FusedDiscriminator::FusedDiscriminator(model::Discriminator& discriminator)
    : s_(std::make_unique<State>(discriminator)) {
  State& s = *s_;
  s.mixed = discriminator.kind() == core::DiscriminatorKind::kMixed;
  int64_t covered = 0;
  for (int c = 0; c < s.layout.num_classes(); ++c) {
    std::vector<Dense> layers;
    for (const torch::nn::Linear& l : discriminator.mlp(c)->layers()) {
      Dense dl = DenseOf(l);
      dl.weight.grad = torch::zeros_like(l->weight);
      dl.bias.grad = torch::zeros_like(l->bias);
      s.params.push_back(dl.weight);
      s.params.push_back(dl.bias);
      covered += l->weight.numel() + l->bias.numel();
      layers.push_back(dl);
    }
    MIXTURE_CHECK(layers.size() == 3 && layers.back().out == 1);
    std::vector<Dense> twins = layers;
    for (Dense& dl : twins) {
      dl.weight.grad = torch::zeros_like(dl.weight.value);
      dl.bias.grad = torch::zeros_like(dl.bias.value);
      s.expert_params.push_back(dl.weight);
      s.expert_params.push_back(dl.bias);
    }
    s.nets.push_back(std::move(layers));
    s.expert_nets.push_back(std::move(twins));
  }
  int64_t total = 0;
  for (const auto& p : discriminator.parameters()) total += p.numel();
  MIXTURE_CHECK(covered == total);
}

FusedDiscriminator::~FusedDiscriminator() = default;

void FusedDiscriminator::State::Forward(const Steps& st, const std::vector<int>& order, Pass& pass) {
  const int N = layout.num_agents(), TL = layout.team_logits();
  const int64_t count = st.count;
  pass.onehot.assign(static_cast<size_t>(count) * TL, 0.0f);
  for (int64_t j = 0; j < count; ++j) {
    OneHotRow(layout, st.actions, st.messages, st.rows != nullptr ? st.rows[j] : j, &pass.onehot[static_cast<size_t>(j) * TL]);
  }
  const int C = layout.num_classes();
  ObservationNonzeros(layout, st.obs, st.rows, count, &pass.obs_nz);
  pass.in.resize(C);
  pass.in_nz.resize(C);
  pass.sparse.resize(C);
  pass.h1.resize(C);
  pass.h2.resize(C);
  pass.out.resize(C);
  pass.logits.resize(static_cast<size_t>(count) * N);
  for (int c = 0; c < C; ++c) ClassLogits(c, st, order, pass);
}

bool FusedDiscriminator::State::SparseInputs(int c, const Steps& st, const std::vector<int>& order, Pass& pass) const {
  const int N = layout.num_agents(), k = layout.comm_size();
  const core::ClassLayout& cl = layout.cls(c);
  kernels::SparseRows& in = pass.in_nz[c];
  in.Clear(nets[c][0].in);
  for (int64_t j = 0; j < st.count; ++j) {
    const int64_t row = st.rows != nullptr ? st.rows[j] : j;
    for (int a = 0; a < cl.count; ++a) {
      const int i = cl.first_agent + a;
      int at = 0;
      if (mixed) {
        for (int x : order) {
          in.AppendRowOf(pass.obs_nz, static_cast<int>(j * N + x), at);
          at += layout.obs_size(x);
        }
      } else {
        in.AppendRowOf(pass.obs_nz, static_cast<int>(j * N + i), 0);
        at = cl.obs_size;
      }
      if (k > 0) in.Append(at + static_cast<int>(st.messages[row * N + i]), 1.0f);
      in.Append(at + k + static_cast<int>(st.actions[row * N + i]), 1.0f);
      in.EndRow();
    }
  }
  return in.Density() <= kernels::kSparseMaxDensity;
}

void FusedDiscriminator::State::DenseInputs(int c, const Steps& st, const std::vector<int>& order, Pass& pass) const {
  const int F = layout.team_obs_size(), TL = layout.team_logits();
  const core::ClassLayout& cl = layout.cls(c);
  const int nc = cl.count, in_c = nets[c][0].in;
  // Inputs: every agent's observation in `order` (mixed) or the agent's own (local), then the
  // agent's one-hot action (and message).
  std::vector<float>& in = pass.in[c];
  in.resize(static_cast<size_t>(st.count) * nc * in_c);
  for (int64_t j = 0; j < st.count; ++j) {
    const float* o = st.obs + (st.rows != nullptr ? st.rows[j] : j) * F;
    for (int a = 0; a < nc; ++a) {
      const int i = cl.first_agent + a;
      float* dst = &in[(static_cast<size_t>(j) * nc + a) * in_c];
      if (mixed) {
        for (int x : order) {
          std::memcpy(dst, o + layout.obs_offset(x), sizeof(float) * layout.obs_size(x));
          dst += layout.obs_size(x);
        }
      } else {
        std::memcpy(dst, o + layout.obs_offset(i), sizeof(float) * cl.obs_size);
        dst += cl.obs_size;
      }
      std::memcpy(dst, &pass.onehot[static_cast<size_t>(j) * TL + layout.logit_offset(i)], sizeof(float) * cl.num_logits);
    }
  }
}

void FusedDiscriminator::State::ClassLogits(int c, const Steps& st, const std::vector<int>& order, Pass& pass) {
  const int N = layout.num_agents();
  const core::ClassLayout& cl = layout.cls(c);
  const std::vector<Dense>& mlp = nets[c];
  const int nc = cl.count, W = mlp[0].out;
  const int64_t count = st.count, rows = count * nc;
  pass.h1[c].resize(static_cast<size_t>(rows) * W);
  pass.h2[c].resize(pass.h1[c].size());
  pass.out[c].resize(rows);
  pass.sparse[c] = SparseInputs(c, st, order, pass);
  if (pass.sparse[c]) {
    mlp[0].ForwardSparse(pass.in_nz[c], pass.h1[c].data());
  } else {
    DenseInputs(c, st, order, pass);
    mlp[0].Forward(static_cast<int>(rows), pass.in[c].data(), pass.h1[c].data());
  }
  Relu(pass.h1[c]);
  mlp[1].Forward(static_cast<int>(rows), pass.h1[c].data(), pass.h2[c].data());
  Relu(pass.h2[c]);
  mlp[2].Forward(static_cast<int>(rows), pass.h2[c].data(), pass.out[c].data());
  for (int64_t j = 0; j < count; ++j) {
    for (int a = 0; a < nc; ++a) pass.logits[j * N + cl.first_agent + a] = pass.out[c][static_cast<size_t>(j) * nc + a];
  }
}

void FusedDiscriminator::State::Backward(int64_t count, Pass& pass, const std::vector<float>& dlogits,
                                         const std::vector<std::vector<Dense>>& layers) {
  const int N = layout.num_agents();
  const int C = layout.num_classes();
  pass.d2.resize(C);
  pass.d1.resize(C);
  for (int c = 0; c < C; ++c) {
    const core::ClassLayout& cl = layout.cls(c);
    const std::vector<Dense>& mlp = layers[c];
    const int nc = cl.count, W = mlp[0].out;
    const int rows = static_cast<int>(count * nc);
    std::vector<float> dout(rows);
    for (int64_t j = 0; j < count; ++j) {
      for (int a = 0; a < nc; ++a) dout[j * nc + a] = dlogits[j * N + cl.first_agent + a];
    }
    pass.d2[c].resize(static_cast<size_t>(rows) * W);
    pass.d1[c].resize(pass.d2[c].size());
    mlp[2].Backward(rows, pass.h2[c].data(), dout.data(), pass.d2[c].data());
    ReluBackward(pass.h2[c], pass.d2[c]);
    mlp[1].Backward(rows, pass.h1[c].data(), pass.d2[c].data(), pass.d1[c].data());
    ReluBackward(pass.h1[c], pass.d1[c]);
    if (pass.sparse[c]) {
      mlp[0].BackwardSparse(pass.in_nz[c], pass.d1[c].data());
    } else {
      mlp[0].Backward(rows, pass.in[c].data(), pass.d1[c].data(), nullptr);
    }
  }
}

void FusedDiscriminator::Rewards(const Steps& steps, float* out, const RunOnThreadsFn* threads) {
  torch::NoGradGuard no_grad;
  State& s = *s_;
  const std::vector<int> order = s.DrawOrder();  // one draw for the whole call
  const int N = s.layout.num_agents(), F = s.layout.team_obs_size();
  auto part_work = [&](int part, int parts) {
    // Contiguous share of the steps; the same logits as one pass (every step is computed alone).
    const int64_t begin = steps.count * part / parts, end = steps.count * (part + 1) / parts;
    Steps mine = steps;
    mine.count = end - begin;
    if (steps.rows != nullptr) {
      mine.rows = steps.rows + begin;
    } else {
      mine.obs = steps.obs + begin * F;
      mine.actions = steps.actions + begin * N;
      if (steps.messages != nullptr) mine.messages = steps.messages + begin * N;
    }
    MIXTURE_CHECK(parts <= kMaxThreads);
    State::Pass& pass = s.reward_passes[part];
    s.Forward(mine, order, pass);
    const std::vector<float>& l = pass.logits;
    float* o = out + begin * N;
    // log_sigmoid(x) = min(x, 0) - log1p(exp(-|x|)).
    for (size_t j = 0; j < l.size(); ++j) o[j] = std::min(l[j], 0.0f) - std::log1p(std::exp(-std::abs(l[j])));
  };
  if (s.reward_passes.size() < kMaxThreads) s.reward_passes.resize(kMaxThreads);
  if (threads == nullptr) {
    part_work(0, 1);
  } else {
    (*threads)(part_work);
  }
}

void FusedDiscriminator::State::LossGrad(const Pass& pass, bool expert, std::vector<float>* d, Stats* st) const {
  // softplus(x) = max(x, 0) + log1p(exp(-|x|)); d/dx = sigmoid(x).
  auto softplus = [](float x) { return std::max(x, 0.0f) + std::log1p(std::exp(-std::abs(x))); };
  auto sigmoid = [](float x) { return 1.0f / (1.0f + std::exp(-x)); };
  d->resize(pass.logits.size());
  const double count = static_cast<double>(d->size());
  double loss = 0, prob = 0;
  for (size_t j = 0; j < d->size(); ++j) {
    const float x = pass.logits[j];
    loss += expert ? softplus(-x) : softplus(x);
    prob += sigmoid(x);
    (*d)[j] = expert ? static_cast<float>(-sigmoid(-x) / count) : static_cast<float>(sigmoid(x) / count);
  }
  st->loss += loss / count;
  (expert ? st->expert_prob : st->policy_prob) = prob / count;
}

FusedDiscriminator::Stats FusedDiscriminator::Gradients(const Steps& policy, const Steps& expert,
                                                        const RunOnThreadsFn* threads) {
  torch::NoGradGuard no_grad;
  State& s = *s_;
  // Both draws first, in the order Discriminator::Logits takes them (policy, then expert).
  const std::vector<int> policy_order = s.DrawOrder();
  const std::vector<int> expert_order = s.DrawOrder();
  Stats st, expert_st;
  std::vector<float> dpol, dexp;
  // One batch per part: the policy batch into `params`, the expert one into `expert_params`
  // (split) or after it into `params` (one thread).
  auto batch = [&](bool is_expert, const std::vector<std::vector<Dense>>& layers) {
    State::Pass& pass = is_expert ? s.expert_pass : s.policy_pass;
    s.Forward(is_expert ? expert : policy, is_expert ? expert_order : policy_order, pass);
    s.LossGrad(pass, is_expert, is_expert ? &dexp : &dpol, is_expert ? &expert_st : &st);
    s.Backward((is_expert ? expert : policy).count, pass, is_expert ? dexp : dpol, layers);
  };
  for (Param& p : s.params) std::memset(p.g(), 0, sizeof(float) * p.grad.numel());
  if (threads == nullptr) {
    batch(false, s.nets);
    batch(true, s.nets);
  } else {
    for (Param& p : s.expert_params) std::memset(p.g(), 0, sizeof(float) * p.grad.numel());
    (*threads)([&batch, &s](int part, int parts) {
      if (part == 0) batch(false, s.nets);
      if (part == 1 || (parts == 1 && part == 0)) batch(true, parts == 1 ? s.nets : s.expert_nets);
    });
    for (size_t q = 0; q < s.params.size(); ++q) {
      const int64_t count = s.params[q].grad.numel();
      Eigen::Map<Eigen::ArrayXf>(s.params[q].g(), count) += Eigen::Map<const Eigen::ArrayXf>(s.expert_params[q].g(), count);
    }
  }
  st.loss += expert_st.loss;
  st.expert_prob = expert_st.expert_prob;
  for (Param& p : s.params) p.value.mutable_grad() = p.grad;
  return st;
}

}  // namespace mixture::learner
