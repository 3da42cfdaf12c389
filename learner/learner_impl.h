// Private to learner.cc and learner_state.cc: the Learner's state. Includes torch.
#pragma once

#include <memory>
#include <vector>

#include <torch/torch.h>

#include "common/rng.h"
#include "learner/bc_sampler.h"
#include "learner/critic.h"
#include "learner/discriminator.h"
#include "learner/fused_ppo.h"
#include "learner/learner.h"
#include "learner/returns.h"
#include "learner/team_policy.h"

namespace mixture::learner {

// Demonstrations as tensors: steps of all episodes, flattened in file order.
struct DemoTensors {
  torch::Tensor obs;       // [D, F] (comm-wrapped when the model uses the comm wrapper)
  torch::Tensor actions;   // [D, N] int64
  torch::Tensor messages;  // [D, N] int64, undefined without comm
  std::vector<int> lengths;
  int64_t steps() const { return obs.defined() ? obs.size(0) : 0; }
};

// A rollout packed time-major: [T, E, ...], T = the longest chunk; steps past a chunk's end
// are invalid (mask 0, terminal 1).
struct PackedRollout {
  int64_t T = 0, E = 0;
  torch::Tensor obs, actions, messages, old_log_probs, env_rewards, terminals, mask;
  torch::Tensor segment_hidden;  // [S, N, H]
  std::vector<int64_t> seg_env, seg_start, seg_length;
};

// A minibatch of segments: rows into the flattened [T * E] rollout, time-major [L, B].
struct SegmentBatch {
  int64_t L = 0, B = 0;
  torch::Tensor rows;      // [L * B] int64
  torch::Tensor mask;      // [L, B], 1 = real step
  torch::Tensor segments;  // [B] int64 segment ids (for the stored hidden states)
};

SegmentBatch GatherSegments(const PackedRollout& r, const int64_t* segments, int64_t batch);

struct Learner::Impl {
  Impl(const TrainerConfig& config, std::shared_ptr<const envs::EnvSpec> spec);

  TrainerConfig config;
  std::shared_ptr<const envs::EnvSpec> spec;
  int n = 0, f = 0, h = 0, k = 0;  // agents, team obs floats, hidden, comm size
  TeamPolicy policy;
  Critic critic;
  std::shared_ptr<Discriminator> discriminator;
  std::unique_ptr<torch::optim::Adam> policy_opt;  // PPO/BC trainer: policy; combined: everything
  std::unique_ptr<torch::optim::Adam> critic_opt;  // PPO trainer only
  std::unique_ptr<torch::optim::Adam> discriminator_opt;
  std::vector<torch::Tensor> clipped;              // parameters under the grad-norm clip
  // Whether every optimiser has the state of each parameter it steps (AdamEnsureState ran
  // after the first gradients; cleared when a checkpoint replaces the states).
  bool adam_states_ready = false;
  std::unique_ptr<FusedPpo> fused;                 // set when FusedPpo::Supports(config)
  std::vector<int64_t> fused_rows, fused_lengths;  // FusedUpdate's minibatch, reused
  std::vector<int64_t> fused_bc_rows, fused_bc_lengths;  // and its BC batch
  std::vector<float> fused_bc_h0, fused_bc_final;
  std::unique_ptr<FusedDiscriminator> fused_discriminator;  // discriminator && fused_update
  RewardNormalizer normalizer;
  DemoTensors demos;
  std::vector<int64_t> demo_order;  // discriminator's expert sampling order
  int64_t demo_ptr = 0;
  std::unique_ptr<BcSampler> bc;
  Rng rng;
  int64_t iteration = 0;
  int64_t version = 0;

  void ReseedForIteration();
  // After `demos` grew from `old_steps` steps (and trajectories appended to its lengths): the
  // new steps join demo_order's unconsumed part, and BC gets a sampler over every trajectory
  // that continues `old_bc` (the state of the sampler over the old trajectories).
  Status GrowDemoSamplers(int64_t old_steps, const BcSampler::State* old_bc);
  PackedRollout Pack(const std::vector<TrajectoryChunk>& chunks) const;
  torch::Tensor TrainingRewards(const PackedRollout& r);
  void UpdateDiscriminator(const PackedRollout& r, IterationMetrics* m);
  void PpoEpochs(const PackedRollout& r, const torch::Tensor& rewards, IterationMetrics* m);
  void PpoUpdate(const PackedRollout& r, const SegmentBatch& mb, const torch::Tensor& advantages,
                 const torch::Tensor& targets, IterationMetrics* m);
  // PpoUpdate through the fused pass, for minibatch `segments` [batch] of `r`.
  void FusedUpdate(const PackedRollout& r, const int64_t* segments, int64_t batch,
                   const torch::Tensor& advantages, const torch::Tensor& targets,
                   IterationMetrics* m);
  // One BC minibatch loss (its hidden-state carry is applied after the step by the caller via
  // the returned closure data); `ppo_hidden` is used only for quirk Q3.
  torch::Tensor BcLoss(int batch, std::vector<BcSegment>* segs, torch::Tensor* final_hidden);
  void CarryBcHidden(const std::vector<BcSegment>& segs, const torch::Tensor& final_hidden);
  void ZeroGrad();
  void Step();
};

}  // namespace mixture::learner
