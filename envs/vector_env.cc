#include "envs/vector_env.h"

#include <algorithm>
#include <cstring>

#include "common/logging.h"

namespace mixture::envs {

VectorEnv::VectorEnv(std::shared_ptr<const core::EnvSpec> spec, int num_envs, uint64_t base_seed,
                     int comm_size)
    : spec_(std::move(spec)), base_seed_(base_seed), comm_size_(comm_size) {
  MIXTURE_CHECK(num_envs > 0 && comm_size >= 0);
  const int n = spec_->num_agents();
  team_obs_size_ = spec_->team_obs_size(comm_size_);
  int offset = 0;
  for (int i = 0; i < n; ++i) {
    agent_offset_.push_back(offset);
    agent_size_.push_back(spec_->comm_obs_size(i, comm_size_));
    offset += agent_size_.back();
  }
  slot_senders_ = core::CommSlotSenders(*spec_);
  for (int e = 0; e < num_envs; ++e) envs_.push_back(MakeEnv(spec_));
  episode_index_.assign(num_envs, 0);
  obs_.assign(static_cast<size_t>(num_envs) * team_obs_size_, 0.0f);
  base_obs_.assign(spec_->total_obs_size, 0.0f);
  rewards_.assign(static_cast<size_t>(num_envs) * n, 0.0f);
  dones_.assign(num_envs, 0);
  wons_.assign(num_envs, 0);
  lengths_.assign(num_envs, 0);
  last_messages_.assign(static_cast<size_t>(num_envs) * n, 0);
  Reset();
}

void VectorEnv::Reset() {
  for (int e = 0; e < num_envs(); ++e) ResetEnv(e);
}

std::vector<uint64_t> VectorEnv::current_episodes() const {
  std::vector<uint64_t> out(episode_index_);
  for (auto& k : out) --k;
  return out;
}

void VectorEnv::RestartEpisodes(const std::vector<uint64_t>& current) {
  MIXTURE_CHECK(static_cast<int>(current.size()) == num_envs());
  episode_index_ = current;
  for (int e = 0; e < num_envs(); ++e) ResetEnv(e);
}

void VectorEnv::ResetEnv(int e) {
  const uint64_t seed = Rng::DeriveSeed(Rng::DeriveSeed(base_seed_, e), episode_index_[e]++);
  envs_[e]->Reset(seed);
  const int n = num_agents();
  std::fill_n(last_messages_.begin() + static_cast<size_t>(e) * n, n, 0);  // reset value: 0
  WriteObservation(e);
}

void VectorEnv::WriteObservation(int e) {
  float* row = obs_.data() + static_cast<size_t>(e) * team_obs_size_;
  if (comm_size_ == 0) {
    envs_[e]->Observe(row);
    return;
  }
  envs_[e]->Observe(base_obs_.data());
  const int n = num_agents();
  const int32_t* msgs = last_messages_.data() + static_cast<size_t>(e) * n;
  for (int i = 0; i < n; ++i) {
    float* out = row + agent_offset_[i];
    std::memset(out, 0, sizeof(float) * comm_size_ * (n - 1));
    for (int s = 0; s < n - 1; ++s) out[s * comm_size_ + msgs[slot_senders_[i][s]]] = 1.0f;
    std::memcpy(out + comm_size_ * (n - 1), base_obs_.data() + spec_->obs_offset[i],
                sizeof(float) * spec_->obs_size(i));
  }
}

Status VectorEnv::ValidateActions(const int32_t* actions, const int32_t* messages) const {
  const int n = num_agents();
  if (comm_size_ > 0 && messages == nullptr) {
    return InvalidArgumentError("messages are required with the comm wrapper");
  }
  for (int e = 0; e < num_envs(); ++e) {
    for (int i = 0; i < n; ++i) {
      const int32_t a = actions[e * n + i];
      if (a < 0 || a >= spec_->num_actions(i)) {
        return InvalidArgumentError("env " + std::to_string(e) + " agent " +
                                    spec_->agent_ids[i] + ": action " + std::to_string(a) +
                                    " outside [0, " + std::to_string(spec_->num_actions(i)) + ")");
      }
      if (comm_size_ > 0 && (messages[e * n + i] < 0 || messages[e * n + i] >= comm_size_)) {
        return InvalidArgumentError("env " + std::to_string(e) + " agent " +
                                    spec_->agent_ids[i] + ": message " +
                                    std::to_string(messages[e * n + i]) + " outside [0, " +
                                    std::to_string(comm_size_) + ")");
      }
    }
  }
  return Status::Ok();
}

void VectorEnv::Step(const int32_t* actions, const int32_t* messages, const uint8_t* active) {
  const int n = num_agents();
  for (int e = 0; e < num_envs(); ++e) {
    if (active != nullptr && !active[e]) {
      std::fill_n(rewards_.begin() + static_cast<size_t>(e) * n, n, 0.0f);
      dones_[e] = wons_[e] = 0;
      continue;
    }
    const StepResult r = envs_[e]->Step(actions + static_cast<size_t>(e) * n,
                                        rewards_.data() + static_cast<size_t>(e) * n);
    dones_[e] = r.done;
    wons_[e] = r.won;
    if (r.done) {
      lengths_[e] = envs_[e]->t();
      ResetEnv(e);
      continue;
    }
    if (comm_size_ > 0) {
      MIXTURE_CHECK(messages != nullptr);
      std::copy_n(messages + static_cast<size_t>(e) * n, n,
                  last_messages_.begin() + static_cast<size_t>(e) * n);
    }
    WriteObservation(e);
  }
}

}  // namespace mixture::envs
