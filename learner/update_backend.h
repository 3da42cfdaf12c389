// The update passes of a training iteration behind one interface, chosen once when the Learner
// is created (MakeUpdateBackend): the fused backend (hand-written passes, learner/fused_ppo.h)
// when FusedPpo::Supports(config) (BC+DC included: its epochs through BcMinibatch), else the
// autograd backend (LibTorch modules and autograd).
// Both compute the same losses, gradients and optimiser steps up to float rounding, with the
// same permutation draws (tests/learner/backend_equivalence_test.cc runs whole iterations with
// each). Private to the learner's .cc files; includes torch.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include <torch/torch.h>

#include "learner/learner.h"

namespace mixture::learner {

struct PackedRollout;
struct SegmentRows;
struct TrainingState;

struct DiscriminatorStats {
  double loss = 0, policy_prob = 0, expert_prob = 0;
};

class UpdateBackend {
 public:
  virtual ~UpdateBackend() = default;

  // The discriminator's log D [T, E, N] for every step of the rollout (not yet normalised).
  virtual torch::Tensor DiscriminatorRewards(const PackedRollout& r) = 0;
  // One discriminator minibatch: `count` rollout steps (rows of the flattened [T * E] rollout)
  // against `count` expert steps (rows of the demonstrations), then its Adam step.
  virtual DiscriminatorStats DiscriminatorStep(const PackedRollout& r, const int64_t* policy_rows,
                                               const int64_t* expert_rows, int64_t count) = 0;
  // The critic's values [T, E, N] for GAE, without gradient.
  virtual torch::Tensor Values(const PackedRollout& r) = 0;
  // One PPO minibatch of segments, with the combined trainer's BC term, and the optimiser step
  // (grad-norm clip, Adam); adds the losses and timings to `m`.
  virtual void PpoMinibatch(const PackedRollout& r, const SegmentRows& mb, const torch::Tensor& advantages,
                            const torch::Tensor& targets, IterationMetrics* m) = 0;  // One BC+DC minibatch (Learner::RunBcEpoch): the next `batch` demonstration segments of the
  // epoch, the gradient of their unweighted BcLoss, the policy's Adam step (no clip) and the
  // hidden-state carry to each segment's successor. Returns the loss, or nothing when the
  // epoch has no segments left.
  virtual std::optional<double> BcMinibatch(int batch) = 0;
};

std::unique_ptr<UpdateBackend> MakeAutogradBackend(TrainingState& learner);
std::unique_ptr<UpdateBackend> MakeFusedBackend(TrainingState& learner);

}  // namespace mixture::learner
