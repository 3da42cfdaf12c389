// The fused backend: the hand-written passes of learner/fused_ppo.h for the PPO (+ BC)
// minibatch, the critic values and the discriminator, each minibatch split over the update
// threads, and the clip + Adam step as plain loops split by parameters (learner/adam_step.h).
#include <chrono>
#include <cmath>
#include <cstring>

#include "common/logging.h"
#include "learner/adam_step.h"
#include "learner/fused_ppo.h"
#include "learner/learner_impl.h"
#include "learner/update_backend.h"

namespace mixture::learner {
namespace {

using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point from, Clock::time_point to) {
  return std::chrono::duration<double>(to - from).count();
}

class FusedBackend : public UpdateBackend {
 public:
  explicit FusedBackend(TrainingState& s) : s_(s), ppo_(s.policy, s.critic, s.config) {
    int64_t clipped_elements = 0;  // the split step's norm is over the tracked parameters
    for (const auto& p : s.clipped) clipped_elements += p.numel();
    MIXTURE_CHECK(clipped_elements == ppo_.tracked_elements());
    if (s.discriminator) discriminator_ = std::make_unique<FusedDiscriminator>(*s.discriminator);
    on_threads_ = [this](const std::function<void(int, int)>& fn) { ppo_.RunOnThreads(fn); };
  }

  torch::Tensor DiscriminatorRewards(const PackedRollout& r) override {
    torch::Tensor raw = torch::empty({r.T, r.E, s_.n});
    FusedDiscriminator::Steps steps;
    steps.count = r.T * r.E;
    steps.obs = r.obs.data_ptr<float>();
    steps.actions = r.actions.data_ptr<int64_t>();
    steps.messages = s_.k > 0 ? r.messages.data_ptr<int64_t>() : nullptr;
    discriminator_->Rewards(steps, raw.data_ptr<float>(), split() ? &on_threads_ : nullptr);
    return raw;
  }

  DiscriminatorStats DiscriminatorStep(const PackedRollout& r, const int64_t* policy_rows,
                                       const int64_t* expert_rows, int64_t count) override {
    FusedDiscriminator::Steps pol, exp;
    pol.count = exp.count = count;
    pol.rows = policy_rows;
    pol.obs = r.obs.data_ptr<float>();
    pol.actions = r.actions.data_ptr<int64_t>();
    pol.messages = s_.k > 0 ? r.messages.data_ptr<int64_t>() : nullptr;
    exp.rows = expert_rows;
    exp.obs = s_.demos.obs.data_ptr<float>();
    exp.actions = s_.demos.actions.data_ptr<int64_t>();
    exp.messages = s_.k > 0 ? s_.demos.messages.data_ptr<int64_t>() : nullptr;
    // With update threads: the two batches on two threads, the step split by parameters.
    const FusedDiscriminator::Stats st = discriminator_->Gradients(pol, exp, split() ? &on_threads_ : nullptr);
    if (split()) {
      s_.discriminator_opt->EnsureState();  // a dozen parameters
      ppo_.RunOnThreads([this](int part, int parts) { s_.discriminator_opt->Step(part, parts); });
    } else {
      s_.discriminator_opt->Step();
    }
    return {st.loss, st.policy_prob, st.expert_prob};
  }

  torch::Tensor Values(const PackedRollout& r) override {
    torch::Tensor values = torch::empty({r.T, r.E, s_.n});
    ppo_.Values(r.T * r.E, r.obs.data_ptr<float>(), r.actions.data_ptr<int64_t>(),
                s_.k > 0 ? r.messages.data_ptr<int64_t>() : nullptr, values.data_ptr<float>());
    return values;
  }

  // The pass reads the minibatch in place from the packed rollout (rows of [T * E]); the
  // combined trainer's BC term is a second pass over demonstration segments whose gradient
  // accumulates onto the PPO one.
  void PpoMinibatch(const PackedRollout& r, const SegmentRows& mb, const torch::Tensor& flat_adv,
                    const torch::Tensor& flat_tgt, IterationMetrics* m) override {
    const Clock::time_point t0 = Clock::now();
    MIXTURE_CHECK(flat_adv.is_contiguous() && flat_tgt.is_contiguous());
    FusedBatch fb;
    fb.L = mb.L;
    fb.B = mb.B;
    fb.obs = r.obs.data_ptr<float>();
    fb.actions = r.actions.data_ptr<int64_t>();
    fb.messages = r.messages.defined() ? r.messages.data_ptr<int64_t>() : nullptr;
    fb.old_log_probs = r.old_log_probs.data_ptr<float>();
    fb.advantages = flat_adv.data_ptr<float>();
    fb.targets = flat_tgt.data_ptr<float>();
    fb.h0 = r.segment_hidden.data_ptr<float>();
    fb.rows = mb.rows.data();
    fb.h0_rows = mb.segments;
    fb.lengths = mb.lengths.data();
    const FusedLosses fl = ppo_.Run(fb);
    Clock::time_point t1 = Clock::now();
    m->ppo_forward_seconds += Seconds(t0, t1) - fl.backward_seconds;
    m->ppo_backward_seconds += fl.backward_seconds;
    std::vector<BcSegment> bc_segs;
    if (s_.bc_in_ppo()) bc_segs = s_.bc->Next(s_.config.bc_minibatch);
    if (!bc_segs.empty()) {
      const FusedLosses bl = BcPass(bc_segs, s_.config.bc_weight);
      m->bc_loss += bl.policy;
      const Clock::time_point t2 = Clock::now();
      m->ppo_forward_seconds += Seconds(t1, t2) - bl.backward_seconds;
      m->ppo_backward_seconds += bl.backward_seconds;
      t1 = t2;
    }
    Step(/*bc_only=*/false);
    m->ppo_step_seconds += Seconds(t1, Clock::now());
    CarryBcHidden(bc_segs);
    m->policy_loss += fl.policy;
    m->value_loss += fl.value;
    m->mim_loss += fl.mim;
    ++m->updates;
  }

  // BC+DC: the same BC pass with weight 1 on gradients that start from zero, then the
  // policy's Adam step without the clip (the BC trainer's).
  std::optional<double> BcMinibatch(int batch) override {
    const std::vector<BcSegment> segs = s_.bc->Next(batch);
    if (segs.empty()) return std::nullopt;
    ppo_.ZeroGradients();
    const FusedLosses bl = BcPass(segs, 1.0);
    Step(/*bc_only=*/true);
    CarryBcHidden(segs);
    return bl.policy;
  }

 private:
  bool split() const { return ppo_.threads() > 1; }

  // The BC hidden-state carry (§7.3): each segment's end state starts its successor.
  void CarryBcHidden(const std::vector<BcSegment>& segs) {
    const int64_t nh = static_cast<int64_t>(s_.n) * s_.h;
    for (size_t b = 0; b < segs.size(); ++b) {
      if (segs[b].next_segment >= 0) {
        std::memcpy(s_.bc->hidden(segs[b].next_segment), &bc_final_[b * nh], sizeof(float) * nh);
      }
    }
  }

  FusedLosses BcPass(const std::vector<BcSegment>& segs, double weight) {
    BuildBcRows(segs, &bc_rows_);
    const size_t nh = static_cast<size_t>(s_.n) * s_.h;
    bc_h0_.resize(segs.size() * nh);
    bc_final_.resize(bc_h0_.size());
    for (size_t b = 0; b < segs.size(); ++b) {
      std::memcpy(&bc_h0_[b * nh], s_.bc->hidden(segs[b].segment), sizeof(float) * nh);
    }
    FusedBatch demo;
    demo.L = bc_rows_.L;
    demo.B = bc_rows_.B;
    demo.obs = s_.demos.obs.data_ptr<float>();
    demo.actions = s_.demos.actions.data_ptr<int64_t>();
    demo.messages = s_.k > 0 ? s_.demos.messages.data_ptr<int64_t>() : nullptr;
    demo.rows = bc_rows_.rows.data();
    demo.lengths = bc_rows_.lengths.data();
    demo.h0 = bc_h0_.data();
    return ppo_.RunBc(demo, weight, bc_final_.data());
  }

  // With one thread, the clip and Adam as plain loops; with more, split by parameters: the
  // helpers' gradients summed into the .grad buffers together with the norm's partial sums
  // (the tracked parameters are exactly the clipped ones), then each thread steps its share
  // with the clip coefficient applied as it reads the gradients. `bc_only` (BC+DC): the
  // policy's step alone, never clipped.
  void Step(bool bc_only) {
    const auto& c = s_.config;
    const bool clip = c.grad_clip > 0 && !bc_only;
    Adam* critic_opt = bc_only ? nullptr : s_.critic_opt.get();
    if (!split()) {
      if (clip) ClipGradNorm(s_.clipped, c.grad_clip);
      s_.policy_opt->Step();
      if (critic_opt) critic_opt->Step();
      return;
    }
    const double sum = ppo_.SumGradients();
    float scale = 1.0f;
    if (clip) {
      const double coef = c.grad_clip / (std::sqrt(sum) + 1e-6);
      if (coef < 1.0) scale = static_cast<float>(coef);
    }
    if (!s_.adam_states_ready) {
      s_.policy_opt->EnsureState();
      if (s_.critic_opt) s_.critic_opt->EnsureState();
    }
    s_.adam_states_ready = true;
    ppo_.RunOnThreads([this, scale, critic_opt](int part, int parts) {
      s_.policy_opt->Step(part, parts, scale);
      if (critic_opt) critic_opt->Step(part, parts, scale);
    });
  }

  TrainingState& s_;
  FusedPpo ppo_;
  std::unique_ptr<FusedDiscriminator> discriminator_;  // with a discriminator
  RunOnThreadsFn on_threads_;
  SegmentRows bc_rows_;                       // the BC batch, reused
  std::vector<float> bc_h0_, bc_final_;
};

}  // namespace

std::unique_ptr<UpdateBackend> MakeFusedBackend(TrainingState& learner) {
  return std::make_unique<FusedBackend>(learner);
}

}  // namespace mixture::learner
