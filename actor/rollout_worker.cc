#include "model/module_weights.h"
#include "actor/rollout_worker.h"

#include <algorithm>
#include <cstring>

#include <torch/torch.h>

#include "common/logging.h"
#include "common/rng.h"
#include "envs/vector_env.h"
#include "actor/sampler.h"
#include "model/team_policy.h"

namespace mixture::actor {

struct RolloutWorker::Impl {
  Impl(std::shared_ptr<const core::EnvSpec> spec, const core::ModelConfig& model, int num_envs,
       int segment_length, uint64_t seed)
      : venv(spec, num_envs, seed, model.comm_size),
        policy(*spec, model, Rng::DeriveSeed(seed, 7)),
        segment_length(segment_length),
        seed(seed) {
    policy.eval();
  }

  // Appends step data of env e to its chunk.
  void Record(core::TrajectoryChunk& chunk, int e, const float* obs_row, const int32_t* actions,
              const int32_t* messages, const float* log_probs);

  envs::VectorEnv venv;
  model::TeamPolicy policy;
  Sampler sampler{policy};
  int segment_length;
  uint64_t seed;
  uint64_t calls = 0;
};

RolloutWorker::RolloutWorker(std::shared_ptr<const core::EnvSpec> spec, const core::ModelConfig& model,
                             int num_envs, int segment_length, uint64_t seed)
    : impl_(std::make_unique<Impl>(std::move(spec), model, num_envs, segment_length, seed)) {}

RolloutWorker::~RolloutWorker() = default;

int RolloutWorker::num_envs() const { return impl_->venv.num_envs(); }

RolloutWorker::State RolloutWorker::state() const {
  return {impl_->calls, impl_->venv.current_episodes()};
}

Status RolloutWorker::Restore(const State& state) {
  if (static_cast<int>(state.current_episodes.size()) != impl_->venv.num_envs()) {
    return InvalidArgumentError("rollout state has " + std::to_string(state.current_episodes.size()) +
                                " envs, this worker " + std::to_string(impl_->venv.num_envs()));
  }
  impl_->calls = state.calls;
  impl_->venv.RestartEpisodes(state.current_episodes);
  return Status::Ok();
}

Status RolloutWorker::SetWeights(const core::FlatWeights& weights, int64_t version) {
  RETURN_IF_ERROR(model::UnflattenModule(weights, impl_->policy));
  version_ = version;
  return Status::Ok();
}

void RolloutWorker::Impl::Record(core::TrajectoryChunk& chunk, int e, const float* obs_row,
                                 const int32_t* actions, const int32_t* messages,
                                 const float* log_probs) {
  const int n = venv.num_agents();
  const int f = venv.team_obs_size();
  chunk.obs.insert(chunk.obs.end(), obs_row, obs_row + f);
  chunk.actions.insert(chunk.actions.end(), actions + e * n, actions + (e + 1) * n);
  if (messages) chunk.messages.insert(chunk.messages.end(), messages + e * n, messages + (e + 1) * n);
  chunk.log_probs.insert(chunk.log_probs.end(), log_probs + e * n, log_probs + (e + 1) * n);
  ++chunk.length;
}

// Steps: (1) mark segment starts and store hidden states, (2) sample from the policy,
// (3) record and step the active envs, (4) close episodes and retire envs past their quota.
std::vector<core::TrajectoryChunk> RolloutWorker::Collect(int64_t min_team_steps) {
  torch::NoGradGuard no_grad;
  Impl& s = *impl_;
  const int num = s.venv.num_envs(), n = s.venv.num_agents(), f = s.venv.team_obs_size();
  const int h = s.policy.config().hidden;
  const int64_t quota = (min_team_steps + num - 1) / num;
  s.policy.Seed(Rng::DeriveSeed(s.seed, 1000 + s.calls++));

  std::vector<core::TrajectoryChunk> chunks(num);
  std::vector<uint8_t> active(num, 1);
  std::vector<int32_t> since_start(num, 0);  // steps since the current segment started
  std::vector<int32_t> actions(static_cast<size_t>(num) * n), messages;
  if (s.policy.config().comm_size > 0) messages.resize(actions.size());
  for (int e = 0; e < num; ++e) {
    chunks[e].env_index = e;
    chunks[e].policy_version = version_;
    chunks[e].obs.reserve(static_cast<size_t>(quota + s.venv.spec().max_steps) * f);
  }
  torch::Tensor hidden = s.policy.InitialHidden(num);
  std::vector<uint8_t> episode_start(num, 1);
  int remaining = num;
  while (remaining > 0) {
    hidden = hidden.contiguous();
    for (int e = 0; e < num; ++e) {
      if (!active[e] || !(episode_start[e] || since_start[e] >= s.segment_length)) continue;
      chunks[e].segment_starts.push_back(chunks[e].length);
      const float* hp = hidden.data_ptr<float>() + static_cast<size_t>(e) * n * h;
      chunks[e].segment_hidden.insert(chunks[e].segment_hidden.end(), hp, hp + n * h);
      since_start[e] = 0;
      episode_start[e] = 0;
    }
    torch::Tensor obs = torch::from_blob(const_cast<float*>(s.venv.observations()), {num, f},
                                         torch::kFloat32);
    model::SampledActions sample = s.sampler.Sample(obs, hidden);
    torch::Tensor a32 = sample.actions.to(torch::kInt32).contiguous();
    std::memcpy(actions.data(), a32.data_ptr<int32_t>(), sizeof(int32_t) * actions.size());
    if (!messages.empty()) {
      torch::Tensor m32 = sample.messages.to(torch::kInt32).contiguous();
      std::memcpy(messages.data(), m32.data_ptr<int32_t>(), sizeof(int32_t) * messages.size());
    }
    torch::Tensor lp = sample.log_probs.to(torch::kFloat32).contiguous();
    for (int e = 0; e < num; ++e) {
      if (!active[e]) continue;
      s.Record(chunks[e], e, s.venv.observations() + static_cast<size_t>(e) * f, actions.data(),
               messages.empty() ? nullptr : messages.data(), lp.data_ptr<float>());
    }
    s.venv.Step(actions.data(), messages.empty() ? nullptr : messages.data(), active.data());
    hidden = sample.hidden;
    for (int e = 0; e < num; ++e) {
      if (!active[e]) continue;
      core::TrajectoryChunk& c = chunks[e];
      const float* r = s.venv.rewards() + static_cast<size_t>(e) * n;
      c.env_rewards.insert(c.env_rewards.end(), r, r + n);
      const bool done = s.venv.dones()[e] != 0;
      c.terminals.push_back(done ? 1 : 0);
      ++since_start[e];
      ++env_steps_;
      if (!done) continue;
      c.episode_lengths.push_back(s.venv.episode_lengths()[e]);
      c.episode_won.push_back(s.venv.wons()[e]);
      hidden[e].zero_();
      episode_start[e] = 1;
      if (c.length >= quota) {
        active[e] = 0;
        --remaining;
      }
    }
  }
  return chunks;
}

}  // namespace mixture::actor
