// FusedSampler (learner/fused_ppo.h): TeamPolicy::Sample without LibTorch operators.
#include "learner/fused_ppo.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>
#include <vector>

#include "common/logging.h"
#include "learner/fused_kernels.h"
#include "learner/team_policy.h"

namespace mixture::learner {
using namespace fused_kernels;  // NOLINT(build/namespaces)

struct FusedSampler::State {
  TeamPolicy& policy;
  const TeamLayout& layout;
  bool fully_connected = false;
  bool attention = false;
  std::vector<float> xin, enc, gi, gh, hp, y, hi, lg;
  CommBuffers comm;
  // Each class's modules, looked up once (the tensors are the modules' own: data_ptr() is read
  // at every call, so in-place updates and loads are seen).
  struct ClassNets {
    Dense encoder, head;
    torch::Tensor w_ih, w_hh, b_ih, b_hh;
  };
  std::vector<ClassNets> nets;
  explicit State(TeamPolicy& p) : policy(p), layout(p.layout()) {
    for (int c = 0; c < layout.num_classes(); ++c) {
      auto gru = policy.gru(c)->named_parameters();
      nets.push_back({DenseOf(policy.encoder(c)), DenseOf(policy.head(c)), gru["weight_ih_l0"], gru["weight_hh_l0"],
                      gru["bias_ih_l0"], gru["bias_hh_l0"]});
    }
  }
};

bool FusedSampler::Supports(const ModelConfig& m) { return m.fused_sampling; }

FusedSampler::FusedSampler(TeamPolicy& policy) : s_(std::make_unique<State>(policy)) {
  MIXTURE_CHECK(Supports(policy.config()));
  s_->fully_connected = policy.config().comm == CommKind::kFullyConnected;
  s_->attention = policy.config().comm == CommKind::kAttention;
}

FusedSampler::~FusedSampler() = default;

void FusedSampler::Sample(int64_t batch, const float* obs, const float* hidden,
                          uint64_t (*draw)(void*), void* draw_state, int64_t* actions,
                          int64_t* messages, float* log_probs, float* next_hidden) {
  torch::NoGradGuard no_grad;
  State& s = *s_;
  const TeamLayout& layout = s.layout;
  TeamPolicy& policy = s.policy;
  const int B = static_cast<int>(batch), N = layout.num_agents(), F = layout.team_obs_size();
  const int H = policy.config().hidden, k = layout.comm_size();
  // Encoder + one GRU step per class; the new hidden state is the embedding z.
  for (int c = 0; c < layout.num_classes(); ++c) {
    const ClassLayout& cl = layout.cls(c);
    const int nc = cl.count, O = cl.obs_size, rows = B * nc;
    const State::ClassNets& net = s.nets[c];
    const Dense& enc = net.encoder;
    const float* w_ih = net.w_ih.data_ptr<float>();
    const float* w_hh = net.w_hh.data_ptr<float>();
    const float* b_ih = net.b_ih.data_ptr<float>();
    const float* b_hh = net.b_hh.data_ptr<float>();
    s.xin.resize(static_cast<size_t>(rows) * O);
    s.hp.resize(static_cast<size_t>(rows) * H);
    for (int b = 0; b < B; ++b) {
      std::memcpy(&s.xin[static_cast<size_t>(b) * nc * O], obs + static_cast<int64_t>(b) * F + cl.obs_offset,
                  sizeof(float) * nc * O);
      std::memcpy(&s.hp[static_cast<size_t>(b) * nc * H], hidden + (static_cast<int64_t>(b) * N + cl.first_agent) * H,
                  sizeof(float) * nc * H);
    }
    s.enc.resize(static_cast<size_t>(rows) * H);
    enc.Forward(rows, s.xin.data(), s.enc.data());
    Relu(s.enc);
    s.gi.resize(static_cast<size_t>(rows) * 3 * H);
    s.gh.resize(s.gi.size());
    Gemm(false, true, rows, 3 * H, H, 1.0f, s.enc.data(), H, w_ih, H, 0.0f, s.gi.data(), 3 * H);
    Gemm(false, true, rows, 3 * H, H, 1.0f, s.hp.data(), H, w_hh, H, 0.0f, s.gh.data(), 3 * H);
    Eigen::Map<RowArray> gi(s.gi.data(), rows, 3 * H), gh(s.gh.data(), rows, 3 * H);
    gi.rowwise() += Eigen::Map<const Eigen::Array<float, 1, Eigen::Dynamic>>(b_ih, 3 * H);
    gh.rowwise() += Eigen::Map<const Eigen::Array<float, 1, Eigen::Dynamic>>(b_hh, 3 * H);
    s.y.resize(s.hp.size());
    const RowArray r = 1.0f / (1.0f + (-(gi.leftCols(H) + gh.leftCols(H))).exp());
    const RowArray u = 1.0f / (1.0f + (-(gi.middleCols(H, H) + gh.middleCols(H, H))).exp());
    const RowArray nn = (gi.rightCols(H) + r * gh.rightCols(H)).tanh();
    Eigen::Map<RowArray>(s.y.data(), rows, H) = (1.0f - u) * nn + u * Eigen::Map<const RowArray>(s.hp.data(), rows, H);
    for (int b = 0; b < B; ++b) {
      std::memcpy(next_hidden + (static_cast<int64_t>(b) * N + cl.first_agent) * H, &s.y[static_cast<size_t>(b) * nc * H],
                  sizeof(float) * nc * H);
    }
  }
  // Attention communication over each row's agents: the heads read its output.
  const float* head_src = next_hidden;
  if (s.attention) {
    MultiHeadAttention& mha = policy.comm_attention();
    torch::nn::LayerNorm& ln = policy.comm_norm();
    CommForwardPass(B, N, H, next_hidden, mha->in_proj_weight.data_ptr<float>(), mha->in_proj_bias.data_ptr<float>(),
                    DenseOf(mha->out_proj), ln->weight.data_ptr<float>(), ln->bias.data_ptr<float>(), ln->options.eps(),
                    s.comm);
    head_src = s.comm.y.data();
  }
  // Heads and sampling.
  auto uniform = [&]() { return static_cast<float>(static_cast<double>(draw(draw_state) >> 11) * 0x1.0p-53); };
  // Softmax of l[0..size) into p; one inverse-CDF draw; returns the index and its log-prob.
  std::vector<float> p;
  auto sample = [&](const float* l, int size, float* logp) {
    p.resize(size);
    float mx = l[0];
    for (int x = 1; x < size; ++x) mx = std::max(mx, l[x]);
    float sum = 0.0f;
    for (int x = 0; x < size; ++x) {
      p[x] = std::exp(l[x] - mx);
      sum += p[x];
    }
    const float target = uniform() * sum;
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
  };
  for (int c = 0; c < layout.num_classes(); ++c) {
    const ClassLayout& cl = layout.cls(c);
    const Dense& head = s.nets[c].head;
    const int nc = cl.count, rows = B * nc, hin = head.in, A = cl.num_logits;
    s.hi.resize(static_cast<size_t>(rows) * hin);
    for (int a = 0; a < nc; ++a) {
      const int i = cl.first_agent + a;
      std::vector<int> slots;
      if (s.fully_connected) slots = policy.head_permuter().DrawOthers(i);
      slots.push_back(i);
      for (int b = 0; b < B; ++b) {
        float* dst = &s.hi[(static_cast<size_t>(b) * nc + a) * hin];
        for (size_t j = 0; j < slots.size(); ++j) {
          std::memcpy(dst + j * H, head_src + (static_cast<int64_t>(b) * N + slots[j]) * H, sizeof(float) * H);
        }
      }
    }
    s.lg.resize(static_cast<size_t>(rows) * A);
    head.Forward(rows, s.hi.data(), s.lg.data());
    for (int b = 0; b < B; ++b) {
      for (int a = 0; a < nc; ++a) {
        const float* l = &s.lg[(static_cast<size_t>(b) * nc + a) * A];
        const int64_t at = static_cast<int64_t>(b) * N + cl.first_agent + a;
        float lp = 0.0f;
        actions[at] = sample(l + k, cl.num_actions, &lp);
        if (k > 0) messages[at] = sample(l, k, &lp);
        log_probs[at] = lp;
      }
    }
  }
}

}  // namespace mixture::learner
