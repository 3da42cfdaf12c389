// Private to the learner's .cc files: the training state behind Learner, the packed rollout,
// and the minibatch rows both update backends read. Includes torch.
#pragma once

#include <memory>
#include <vector>

#include <torch/torch.h>

#include "common/rng.h"
#include "learner/adam_step.h"
#include "learner/bc_sampler.h"
#include "learner/learner.h"
#include "learner/returns.h"
#include "learner/update_backend.h"
#include "model/critic.h"
#include "model/discriminator.h"
#include "model/team_policy.h"

namespace mixture::learner {

// Demonstrations as tensors: steps of all episodes, flattened in file order.
struct DemoTensors {
  torch::Tensor obs;       // [D, F] (comm-wrapped when the model uses the comm wrapper)
  torch::Tensor actions;   // [D, N] int64
  torch::Tensor messages;  // [D, N] int64, undefined without comm
  std::vector<int> lengths;
  int64_t steps() const { return obs.defined() ? obs.size(0) : 0; }
};

DemoTensors MakeDemoTensors(const core::EnvSpec& spec, const std::vector<proto::DemoEpisode>& episodes,
                            int comm_size);

// A rollout packed time-major: [T, E, ...], T = the longest chunk; steps past a chunk's end
// are invalid (mask 0, terminal 1).
struct PackedRollout {
  int64_t T = 0, E = 0;
  torch::Tensor obs, actions, messages, old_log_probs, env_rewards, terminals, mask;
  torch::Tensor segment_hidden;  // [S, N, H]
  std::vector<int64_t> seg_env, seg_start, seg_length;
};

// A minibatch of B sequences read in place through rows, time-major [L, B]: step (t, b) is
// rows[t * B + b]; a sequence shorter than L repeats its last row (lengths[b] real steps).
struct SegmentRows {
  int64_t L = 0, B = 0;
  std::vector<int64_t> rows, lengths;
  const int64_t* segments = nullptr;  // PPO: the segment ids (their stored hidden states)
};

// PPO minibatch `segments` [batch] of the rollout (rows of its flattened [T * E] steps).
void BuildSegmentRows(const PackedRollout& r, const int64_t* segments, int64_t batch, SegmentRows* out);
// BC segments (rows of the demonstrations).
void BuildBcRows(const std::vector<BcSegment>& segs, SegmentRows* out);

torch::Tensor LongTensor(const std::vector<int64_t>& v);

// Everything a Learner trains and the backends update.
struct TrainingState {
  TrainingState(const core::TrainerConfig& config, std::shared_ptr<const core::EnvSpec> spec);

  core::TrainerConfig config;
  std::shared_ptr<const core::EnvSpec> spec;
  int n = 0, f = 0, h = 0, k = 0;  // agents, team obs floats, hidden, comm size
  model::TeamPolicy policy;
  model::Critic critic;
  std::shared_ptr<model::Discriminator> discriminator;
  std::unique_ptr<Adam> policy_opt;  // PPO/BC trainer: policy; combined: everything
  std::unique_ptr<Adam> critic_opt;  // PPO trainer only
  std::unique_ptr<Adam> discriminator_opt;
  std::vector<torch::Tensor> clipped;              // parameters under the grad-norm clip
  // Whether every optimiser has the state of each parameter it steps (Adam::EnsureState ran
  // after the first gradients; cleared when a checkpoint replaces the states).
  bool adam_states_ready = false;
  std::unique_ptr<UpdateBackend> backend;          // fused or autograd, chosen at creation
  RewardNormalizer normalizer;
  DemoTensors demos;
  std::vector<int64_t> demo_order;  // discriminator's expert sampling order
  int64_t demo_ptr = 0;
  std::unique_ptr<BcSampler> bc;
  Rng rng;
  int64_t iteration = 0;
  int64_t version = 0;

  bool bc_in_ppo() const { return config.combined && config.bc_weight > 0 && bc != nullptr; }
  void ReseedForIteration();
  // After `demos` grew from `old_steps` steps (and trajectories appended to its lengths): the
  // new steps join demo_order's unconsumed part, and BC gets a sampler over every trajectory
  // that continues `old_bc` (the state of the sampler over the old trajectories).
  Status GrowDemoSamplers(int64_t old_steps, const BcSampler::State* old_bc);
  PackedRollout Pack(const std::vector<core::TrajectoryChunk>& chunks) const;
  torch::Tensor TrainingRewards(const PackedRollout& r);
  void UpdateDiscriminator(const PackedRollout& r, IterationMetrics* m);
  void PpoEpochs(const PackedRollout& r, const torch::Tensor& rewards, IterationMetrics* m);
  // One BC minibatch loss through LibTorch; `final_hidden` gets each segment's last GRU state
  // (CarryBcHidden hands it to the next segment after the step).
  torch::Tensor BcLoss(int batch, std::vector<BcSegment>* segs, torch::Tensor* final_hidden);
  void CarryBcHidden(const std::vector<BcSegment>& segs, const torch::Tensor& final_hidden);
  void ZeroGrad();
};

struct Learner::Impl : TrainingState {
  using TrainingState::TrainingState;
};

}  // namespace mixture::learner
