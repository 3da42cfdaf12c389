// FusedSampler (learner/fused_ppo.h): TeamPolicy::Sample without LibTorch operators.
#include "actor/fused_sampler.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>
#include <vector>

#include "common/logging.h"
#include "model/fused_layers.h"
#include "kernels/gru_gates.h"
#include "model/team_policy.h"

namespace mixture::actor {
using namespace model::fused_kernels;  // NOLINT(build/namespaces)

struct FusedSampler::State {
  model::TeamPolicy& policy;
  const core::TeamLayout& layout;
  bool fully_connected = false;
  bool attention = false;
  std::vector<float> xin, enc, gi, gh, hp, y, hi, lg, p;
  CommBuffers comm;
  // Each class's modules, looked up once (the tensors are the modules' own: data_ptr() is read
  // at every call, so in-place updates and loads are seen).
  struct ClassNets {
    Dense encoder, head;
    torch::Tensor w_ih, w_hh, b_ih, b_hh;
  };
  std::vector<ClassNets> nets;
  explicit State(model::TeamPolicy& p) : policy(p), layout(p.layout()) {
    for (int c = 0; c < layout.num_classes(); ++c) {
      auto gru = policy.gru(c)->named_parameters();
      nets.push_back({DenseOf(policy.encoder(c)), DenseOf(policy.head(c)), gru["weight_ih_l0"], gru["weight_hh_l0"],
                      gru["bias_ih_l0"], gru["bias_hh_l0"]});
    }
  }

  // Encoder + one GRU step of class c's agents: obs [B, F], hidden [B, N, H] -> their rows of
  // next_hidden (the new embedding z).
  void EncodeStep(int c, int B, const float* obs, const float* hidden, float* next_hidden);
  // Class c's heads on head_src [B, N, H] and one draw per action (then message) of each agent.
  void HeadsAndSample(int c, int B, const float* head_src, uint64_t (*draw)(void*), void* draw_state,
                      int64_t* actions, int64_t* messages, float* log_probs);
  // Softmax of l[0..size), one inverse-CDF draw at `uniform`; adds the pick's log-prob to logp.
  int Pick(const float* l, int size, float uniform, float* logp);
};

bool FusedSampler::Supports(const core::ModelConfig& m) { return m.fused_sampling; }

FusedSampler::FusedSampler(model::TeamPolicy& policy) : s_(std::make_unique<State>(policy)) {
  MIXTURE_CHECK(Supports(policy.config()));
  s_->fully_connected = policy.config().comm == core::CommKind::kFullyConnected;
  s_->attention = policy.config().comm == core::CommKind::kAttention;
}

FusedSampler::~FusedSampler() = default;

void FusedSampler::Sample(int64_t batch, const float* obs, const float* hidden,
                          uint64_t (*draw)(void*), void* draw_state, int64_t* actions,
                          int64_t* messages, float* log_probs, float* next_hidden) {
  torch::NoGradGuard no_grad;
  State& s = *s_;
  const int B = static_cast<int>(batch), N = s.layout.num_agents(), H = s.policy.config().hidden;
  for (int c = 0; c < s.layout.num_classes(); ++c) s.EncodeStep(c, B, obs, hidden, next_hidden);
  // Attention communication over each row's agents: the heads read its output.
  const float* head_src = next_hidden;
  if (s.attention) {
    model::MultiHeadAttention& mha = s.policy.comm_attention();
    torch::nn::LayerNorm& ln = s.policy.comm_norm();  // null without comm_layer_norm
    const CommShape shape{B, N, H, s.policy.config().comm_heads};
    CommForwardPass(shape, next_hidden, mha->in_proj_weight.data_ptr<float>(), mha->in_proj_bias.data_ptr<float>(),
                    DenseOf(mha->out_proj), ln ? ln->weight.data_ptr<float>() : nullptr,
                    ln ? ln->bias.data_ptr<float>() : nullptr, ln ? ln->options.eps() : 0.0, s.comm);
    head_src = s.comm.y.data();
  }
  for (int c = 0; c < s.layout.num_classes(); ++c) {
    s.HeadsAndSample(c, B, head_src, draw, draw_state, actions, messages, log_probs);
  }
}

void FusedSampler::State::EncodeStep(int c, int B, const float* obs, const float* hidden, float* next_hidden) {
  const int N = layout.num_agents(), F = layout.team_obs_size(), H = policy.config().hidden;
  const core::ClassLayout& cl = layout.cls(c);
  const int nc = cl.count, O = cl.obs_size, rows = B * nc;
  const ClassNets& net = nets[c];
  xin.resize(static_cast<size_t>(rows) * O);
  hp.resize(static_cast<size_t>(rows) * H);
  for (int b = 0; b < B; ++b) {
    std::memcpy(&xin[static_cast<size_t>(b) * nc * O], obs + static_cast<int64_t>(b) * F + cl.obs_offset, sizeof(float) * nc * O);
    std::memcpy(&hp[static_cast<size_t>(b) * nc * H], hidden + (static_cast<int64_t>(b) * N + cl.first_agent) * H,
                sizeof(float) * nc * H);
  }
  enc.resize(static_cast<size_t>(rows) * H);
  net.encoder.Forward(rows, xin.data(), enc.data());
  Relu(enc);
  gi.resize(static_cast<size_t>(rows) * 3 * H);
  gh.resize(gi.size());
  Gemm(false, true, rows, 3 * H, H, 1.0f, enc.data(), H, net.w_ih.data_ptr<float>(), H, 0.0f, gi.data(), 3 * H);
  Gemm(false, true, rows, 3 * H, H, 1.0f, hp.data(), H, net.w_hh.data_ptr<float>(), H, 0.0f, gh.data(), 3 * H);
  y.resize(hp.size());
  kernels::GruGatesForward(rows, H, gi.data(), gh.data(), net.b_ih.data_ptr<float>(), net.b_hh.data_ptr<float>(), hp.data(),
                  nullptr, nullptr, nullptr, y.data());
  for (int b = 0; b < B; ++b) {
    std::memcpy(next_hidden + (static_cast<int64_t>(b) * N + cl.first_agent) * H, &y[static_cast<size_t>(b) * nc * H],
                sizeof(float) * nc * H);
  }
}

void FusedSampler::State::HeadsAndSample(int c, int B, const float* head_src, uint64_t (*draw)(void*),
                                         void* draw_state, int64_t* actions, int64_t* messages, float* log_probs) {
  const int N = layout.num_agents(), H = policy.config().hidden, k = layout.comm_size();
  const core::ClassLayout& cl = layout.cls(c);
  const Dense& head = nets[c].head;
  const int nc = cl.count, rows = B * nc, hin = head.in, A = cl.num_logits;
  auto uniform = [&]() { return static_cast<float>(static_cast<double>(draw(draw_state) >> 11) * 0x1.0p-53); };
  // Head inputs: [z_j of the other agents, permuted; z_i] (fully connected) or z_i / y_i.
  hi.resize(static_cast<size_t>(rows) * hin);
  for (int a = 0; a < nc; ++a) {
    const int i = cl.first_agent + a;
    std::vector<int> slots;
    if (fully_connected) slots = policy.head_permuter().DrawOthers(i);
    slots.push_back(i);
    for (int b = 0; b < B; ++b) {
      float* dst = &hi[(static_cast<size_t>(b) * nc + a) * hin];
      for (size_t j = 0; j < slots.size(); ++j) {
        std::memcpy(dst + j * H, head_src + (static_cast<int64_t>(b) * N + slots[j]) * H, sizeof(float) * H);
      }
    }
  }
  lg.resize(static_cast<size_t>(rows) * A);
  head.Forward(rows, hi.data(), lg.data());
  for (int b = 0; b < B; ++b) {
    for (int a = 0; a < nc; ++a) {
      const float* l = &lg[(static_cast<size_t>(b) * nc + a) * A];
      const int64_t at = static_cast<int64_t>(b) * N + cl.first_agent + a;
      float lp = 0.0f;
      actions[at] = Pick(l + k, cl.num_actions, uniform(), &lp);
      if (k > 0) messages[at] = Pick(l, k, uniform(), &lp);
      log_probs[at] = lp;
    }
  }
}

int FusedSampler::State::Pick(const float* l, int size, float uniform, float* logp) {
  p.resize(size);
  float mx = l[0];
  for (int x = 1; x < size; ++x) mx = std::max(mx, l[x]);
  float sum = 0.0f;
  for (int x = 0; x < size; ++x) {
    p[x] = std::exp(l[x] - mx);
    sum += p[x];
  }
  const float target = uniform * sum;
  int pick = size - 1;
  float acc = 0.0f;
  for (int x = 0; x < size; ++x) {
    acc += p[x];
    if (target < acc) {
      pick = x;
      break;
    }
  }
  while (pick > 0 && p[pick] == 0.0f) --pick;  // never a zero-probability index
  *logp += l[pick] - mx - std::log(sum);
  return pick;
}

}  // namespace mixture::actor
