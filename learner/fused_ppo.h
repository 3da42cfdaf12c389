// Hand-written forward and backward passes that replace LibTorch operators in the hot loops
// of training (the LibTorch modules stay the owners of every parameter and of the optimiser
// state; these passes read the weights in place and write .grad):
//   FusedPpo            one PPO minibatch, loss = PpoPolicyLoss + value_coef * ValueLoss +
//                       TeamPolicy::MimLoss, for every model (comm none / fully connected /
//                       attention with LayerNorm; MIM none / MLP / attention), plus the
//                       combined trainer's BC term (RunBc);
//   FusedDiscriminator  GAIL rewards and the discriminator's minibatch gradients;
//   FusedCriticValues   the critic values GAE needs.
// Each computes what the LibTorch path computes, with the same permutation draws from the same
// permuters in the same order (tests/learner/fused_ppo_test.cc compares losses and every
// parameter's gradient). Small matrix products go to SmallGemm (kernels/small_gemm.h), large
// ones to the BLAS LibTorch loads; the rest is vectorised loops over preallocated buffers, so a
// minibatch costs a few dozen products instead of the autograd graph's hundreds of small
// operators.
//
// Differences from the autograd path, none of which changes a result beyond float rounding:
// padded steps after a segment's end are not computed at all (the losses mask them out, and
// a step's outputs never depend on later steps); segments are processed longest first; the
// first layers that read observations and one-hot actions (encoders, critic, discriminator)
// sum only their inputs' nonzeros when those are sparse (kernels/sparse_rows.h); the
// sampler draws by inverse CDF instead of torch::multinomial (same distribution, other draws).
// Not thread-safe (a FusedPpo runs its own helper threads); the modules must outlive the passes.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>

namespace mixture::model {
class TeamPolicy;
class Critic;
class Discriminator;
}  // namespace mixture::model
namespace mixture::core {
struct TrainerConfig;
}  // namespace mixture::core

namespace mixture::learner {

// One minibatch, time-major [L, B, ...] row-major buffers as PpoUpdate gathers them. The mask
// must be a prefix per segment (1 for its first steps, then 0).
// Runs fn(part, parts) once on each of `parts` threads and returns when all have finished
// (FusedPpo::RunOnThreads).
using RunOnThreadsFn = std::function<void(const std::function<void(int part, int parts)>&)>;

struct FusedBatch {
  int64_t L = 0, B = 0;
  const float* obs = nullptr;            // [L, B, F]
  const int64_t* actions = nullptr;      // [L, B, N]
  const int64_t* messages = nullptr;     // [L, B, N]; nullptr without comm
  const float* old_log_probs = nullptr;  // [L, B, N]
  const float* advantages = nullptr;     // [L, B, N] (normalised inside, as PpoPolicyLoss)
  const float* targets = nullptr;        // [L, B, N] value targets
  const float* mask = nullptr;           // [L, B]
  const float* h0 = nullptr;             // [B, N, H] hidden state at each segment's start
  // Optional indirection, so a minibatch can be read in place from a whole rollout: with
  // `rows`, step (t, b) is row rows[t * B + b] of obs / actions / ... (then [R, ...] arrays);
  // with `h0_rows`, segment b's start state is h0[h0_rows[b]]; with `lengths` (steps of each
  // segment), `mask` is not read.
  const int64_t* rows = nullptr;     // [L * B]
  const int64_t* h0_rows = nullptr;  // [B]
  const int64_t* lengths = nullptr;  // [B]
};

struct FusedLosses {
  double policy = 0, value = 0, mim = 0;  // the three terms (mim includes lambda_mim)
  double forward_seconds = 0, backward_seconds = 0;
};

class FusedPpo {
 public:
  // Whether `config` uses the fused passes: config.fused_update set, and not quirk Q3 with BC
  // in the step (it needs the PPO forward's final hidden state). BC+DC uses RunBc alone.
  static bool Supports(const core::TrainerConfig& config);

  // With config.update_threads > 1, each minibatch's segments are split over that many threads
  // (the caller and helpers owned by this object) and their gradients summed.
  FusedPpo(model::TeamPolicy& policy, model::Critic& critic, const core::TrainerConfig& config);
  ~FusedPpo();
  FusedPpo(const FusedPpo&) = delete;
  FusedPpo& operator=(const FusedPpo&) = delete;

  // Forward and backward of the minibatch. Every policy and critic parameter's .grad is set
  // (replaced) to the gradient of this minibatch's loss; with update_threads > 1 only once
  // SumGradients has run (the helpers' shares wait in their own buffers until then).
  FusedLosses Run(const FusedBatch& batch);

  // After Run, for the combined trainer: adds the gradient of weight * BcLoss of a batch of
  // demonstration segments (actions / messages / obs / h0 / mask or lengths / rows as in
  // FusedBatch; old_log_probs, advantages and targets are not read) to the policy's gradients
  // (with update_threads > 1: to each thread's buffers, summed by SumGradients).
  // Returns the unweighted BC loss in `policy`; writes each segment's GRU state after its last
  // step to final_hidden [B, N, H] (the state BcSampler carries to the next segment).
  FusedLosses RunBc(const FusedBatch& batch, double weight, float* final_hidden);
  // Sets every tracked parameter's gradient to 0 (BC+DC: before a RunBc without a Run).
  void ZeroGradients();

  // Critic::Forward without gradient over `rows` team steps: obs [rows, F], actions /
  // messages [rows, N] (messages nullptr without comm) -> values [rows, N]. Draws the same
  // permutations as Critic::Forward (one per target agent per call).
  void Values(int64_t rows, const float* obs, const int64_t* actions, const int64_t* messages,
              float* values);

  // After Run (and RunBc): adds the helper threads' gradients into the .grad buffers, split by
  // parameters over the threads, and returns the squared 2-norm of the whole gradient (every
  // policy and critic parameter), which the clip needs. With one thread, only the norm.
  double SumGradients();
  // Elements of the parameters the passes track (every policy and critic parameter).
  int64_t tracked_elements() const;

  // update_threads; RunOnThreads runs fn(part, parts) once on each of them (the caller is
  // part 0) and returns when all have finished, e.g. the optimiser step split by parameters.
  int threads() const;
  void RunOnThreads(const std::function<void(int part, int parts)>& fn);

  struct State;  // one worker: buffers, tracked parameters and their gradients

 private:
  struct Workers;
  std::unique_ptr<State> s_;
  std::unique_ptr<Workers> w_;  // update_threads > 1
};

// The discriminator's two jobs without autograd: GAIL rewards over a rollout and the
// gradient of one discriminator minibatch (DiscriminatorLoss of a policy and an expert batch),
// with the same permutation draws as Discriminator::Logits (one per call: rewards; policy
// batch, then expert batch). Works for both kinds (mixed, local).
class FusedDiscriminator {
 public:
  explicit FusedDiscriminator(model::Discriminator& discriminator);
  ~FusedDiscriminator();
  FusedDiscriminator(const FusedDiscriminator&) = delete;
  FusedDiscriminator& operator=(const FusedDiscriminator&) = delete;

  // Team steps read through a row list: step j is row rows[j] of obs [.., F] and actions /
  // messages [.., N] (messages nullptr without comm); rows nullptr = rows 0, 1, ...
  struct Steps {
    int64_t count = 0;
    const int64_t* rows = nullptr;
    const float* obs = nullptr;
    const int64_t* actions = nullptr;
    const int64_t* messages = nullptr;
  };
  // log D = log_sigmoid(logits) -> out [count, N]. With `threads`, contiguous shares of the
  // steps are spread over them (the same values up to the rounding of the products).
  void Rewards(const Steps& steps, float* out, const RunOnThreadsFn* threads = nullptr);
  struct Stats {
    double loss = 0, policy_prob = 0, expert_prob = 0;  // mean sigmoid of each batch's logits
  };
  // Sets (replaces) every discriminator parameter's .grad to d DiscriminatorLoss / d parameter.
  // With `threads` (two or more), the policy batch runs on part 0 and the expert batch on
  // part 1, each into its own gradient buffers, summed after (the same gradient up to the
  // rounding of that sum).
  Stats Gradients(const Steps& policy, const Steps& expert, const RunOnThreadsFn* threads = nullptr);

 private:
  struct State;
  std::unique_ptr<State> s_;
};

// Critic::Forward without gradient over `rows` team steps, for any critic (every model's critic
// is an MLP): obs [rows, F], actions / messages [rows, N] (messages nullptr without comm) ->
// values [rows, N]. Draws the same permutations as Critic::Forward. With `threads`, blocks of
// rows are spread over them (the same values: every row is computed alone).
void FusedCriticValues(model::Critic& critic, int64_t rows, const float* obs, const int64_t* actions,
                       const int64_t* messages, float* values, const RunOnThreadsFn* threads = nullptr);

}  // namespace mixture::learner
