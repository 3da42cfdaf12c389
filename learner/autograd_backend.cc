// The autograd backend: every pass through the LibTorch modules, gradients by autograd, the
// optimisers' own clip and step. The reference for the fused backend.
#include <chrono>

#include "learner/learner_impl.h"
#include "learner/losses.h"
#include "learner/update_backend.h"

namespace mixture::learner {
namespace {

using Clock = std::chrono::steady_clock;

double Lap(Clock::time_point& t) {
  const Clock::time_point now = Clock::now();
  const double s = std::chrono::duration<double>(now - t).count();
  t = now;
  return s;
}

// mask [L, B]: 1 on each sequence's real steps.
torch::Tensor MaskOf(const SegmentRows& mb) {
  torch::Tensor mask = torch::zeros({mb.L, mb.B});
  for (int64_t b = 0; b < mb.B; ++b) mask.narrow(1, b, 1).narrow(0, 0, mb.lengths[b]).fill_(1.0f);
  return mask;
}

class AutogradBackend : public UpdateBackend {
 public:
  explicit AutogradBackend(TrainingState& s) : s_(s) {}

  torch::Tensor DiscriminatorRewards(const PackedRollout& r) override {
    return s_.discriminator->Rewards(r.obs, r.actions, r.messages);
  }

  DiscriminatorStats DiscriminatorStep(const PackedRollout& r, const int64_t* policy_rows,
                                       const int64_t* expert_rows, int64_t count) override {
    const torch::Tensor pr = LongTensor(std::vector<int64_t>(policy_rows, policy_rows + count));
    const torch::Tensor er = LongTensor(std::vector<int64_t>(expert_rows, expert_rows + count));
    auto rows = [](const torch::Tensor& t, int64_t width, const torch::Tensor& idx) {
      return t.defined() ? t.reshape({-1, width}).index_select(0, idx) : torch::Tensor();
    };
    const int f = s_.f, n = s_.n;
    const torch::Tensor pol = s_.discriminator->Logits(rows(r.obs, f, pr), rows(r.actions, n, pr),
                                                       rows(r.messages, n, pr));
    const torch::Tensor exp = s_.discriminator->Logits(rows(s_.demos.obs, f, er), rows(s_.demos.actions, n, er),
                                                       rows(s_.demos.messages, n, er));
    const torch::Tensor loss = DiscriminatorLoss(pol, exp);
    s_.discriminator_opt->ZeroGrad();
    loss.backward();
    s_.discriminator_opt->Step();
    return {loss.item<double>(), torch::sigmoid(pol).mean().item<double>(),
            torch::sigmoid(exp).mean().item<double>()};
  }

  torch::Tensor Values(const PackedRollout& r) override {
    torch::NoGradGuard no_grad;
    return s_.critic.Forward(r.obs, r.actions, r.messages);
  }

  void PpoMinibatch(const PackedRollout& r, const SegmentRows& mb, const torch::Tensor& flat_adv,
                    const torch::Tensor& flat_tgt, IterationMetrics* m) override {
    Clock::time_point t = Clock::now();
    const torch::Tensor rows = LongTensor(mb.rows), mask = MaskOf(mb);
    auto take = [&](const torch::Tensor& flat, int64_t width) {
      return flat.defined() ? flat.reshape({-1, width}).index_select(0, rows).view({mb.L, mb.B, width})
                            : torch::Tensor();
    };
    const int f = s_.f, n = s_.n;
    const torch::Tensor obs = take(r.obs, f), act = take(r.actions, n), msg = take(r.messages, n);
    const torch::Tensor h0 = r.segment_hidden.index_select(
        0, LongTensor(std::vector<int64_t>(mb.segments, mb.segments + mb.B)));
    model::PolicyOutput out = s_.policy.Forward(obs, h0);
    const torch::Tensor lp = s_.policy.LogProb(out.logits, act, msg);
    const torch::Tensor pl = PpoPolicyLoss(lp, take(r.old_log_probs, n), take(flat_adv, n), mask, s_.config.clip);
    const torch::Tensor vl = ValueLoss(s_.critic.Forward(obs, act, msg), take(flat_tgt, n), mask);
    const torch::Tensor mim = s_.policy.MimLoss(out, mask);
    torch::Tensor loss = pl + s_.config.value_coef * vl + mim;
    std::vector<BcSegment> bc_segs;
    torch::Tensor bc_final;
    if (s_.bc_in_ppo()) {
      const torch::Tensor bl = s_.BcLoss(s_.config.bc_minibatch, &bc_segs, &bc_final);
      loss = loss + s_.config.bc_weight * bl;
      m->bc_loss += bl.item<double>();
    }
    m->ppo_forward_seconds += Lap(t);
    s_.ZeroGrad();
    loss.backward();
    m->ppo_backward_seconds += Lap(t);
    if (s_.config.grad_clip > 0) torch::nn::utils::clip_grad_norm_(s_.clipped, s_.config.grad_clip);
    s_.policy_opt->Step();
    if (s_.critic_opt) s_.critic_opt->Step();
    m->ppo_step_seconds += Lap(t);
    if (!bc_segs.empty()) {
      s_.CarryBcHidden(bc_segs, s_.config.q3_bc_hidden_from_ppo ? out.hidden.detach() : bc_final);
    }
    m->policy_loss += pl.item<double>();
    m->value_loss += vl.item<double>();
    m->mim_loss += mim.item<double>();
    ++m->updates;
  }

  std::optional<double> BcMinibatch(int batch) override {
    std::vector<BcSegment> segs;
    torch::Tensor final_hidden;
    const torch::Tensor loss = s_.BcLoss(batch, &segs, &final_hidden);
    if (segs.empty()) return std::nullopt;
    s_.ZeroGrad();
    loss.backward();
    s_.policy_opt->Step();  // the BC trainer does not clip
    s_.CarryBcHidden(segs, final_hidden);
    return loss.item<double>();
  }

 private:
  TrainingState& s_;
};

}  // namespace

std::unique_ptr<UpdateBackend> MakeAutogradBackend(TrainingState& learner) {
  return std::make_unique<AutogradBackend>(learner);
}

}  // namespace mixture::learner
