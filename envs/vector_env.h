// VectorEnv: E copies of one preset stepped together into buffers allocated once (a step
// allocates nothing). Finished episodes reset automatically: after Step, the observation row
// of a done env is the first observation of its next episode, and done/won/episode_length
// describe the episode that just ended. Env e's k-th episode is seeded by
// DeriveSeed(DeriveSeed(base_seed, e), k), so identical seeds give identical trajectories.
// Optionally applies the discrete communication wrapper (§2.7). Not thread-safe.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "common/status.h"
#include "envs/env.h"

namespace mixture::envs {

class VectorEnv {
 public:
  // `comm_size` 0 = no communication wrapper, else K symbols (kCommSize in all experiments).
  VectorEnv(std::shared_ptr<const core::EnvSpec> spec, int num_envs, uint64_t base_seed,
            int comm_size = 0);

  const core::EnvSpec& spec() const { return *spec_; }
  int num_envs() const { return static_cast<int>(envs_.size()); }
  int num_agents() const { return spec_->num_agents(); }
  int comm_size() const { return comm_size_; }
  // Floats per env row of observations(); agent i's slice starts at agent_obs_offset(i).
  int team_obs_size() const { return team_obs_size_; }
  int agent_obs_offset(int agent) const { return agent_offset_[agent]; }
  int agent_obs_size(int agent) const { return agent_size_[agent]; }

  // Starts a new episode in every env (episode counters keep counting, so seeds never repeat).
  void Reset();
  // `actions`: E x N env actions; `messages`: E x N symbols in [0, comm_size) or nullptr when
  // comm is off. Actions out of range abort; call ValidateActions on untrusted input.
  // `active` (E flags, nullptr = all): envs whose flag is 0 are not stepped; their rewards,
  // done and won read 0 and their observation is unchanged.
  void Step(const int32_t* actions, const int32_t* messages = nullptr,
            const uint8_t* active = nullptr);
  Status ValidateActions(const int32_t* actions, const int32_t* messages) const;

  const float* observations() const { return obs_.data(); }  // E x team_obs_size
  const float* rewards() const { return rewards_.data(); }   // E x N, last step
  const uint8_t* dones() const { return dones_.data(); }     // E, last step
  const uint8_t* wons() const { return wons_.data(); }       // E, last step
  // Length of the episode that ended at the last step (valid where dones()[e]).
  const int32_t* episode_lengths() const { return lengths_.data(); }
  const Env& env(int e) const { return *envs_[e]; }

  // Index of the episode each env is playing (for checkpoints), and the inverse: restart every
  // env at the beginning of episode `current[e]` (same seed, same trajectory as before).
  std::vector<uint64_t> current_episodes() const;
  void RestartEpisodes(const std::vector<uint64_t>& current);

 private:
  void ResetEnv(int e);
  void WriteObservation(int e);

  std::shared_ptr<const core::EnvSpec> spec_;
  uint64_t base_seed_;
  int comm_size_;
  int team_obs_size_;
  std::vector<int> agent_offset_;
  std::vector<int> agent_size_;
  std::vector<std::vector<int>> slot_senders_;
  std::vector<std::unique_ptr<Env>> envs_;
  std::vector<uint64_t> episode_index_;
  std::vector<float> obs_;
  std::vector<float> base_obs_;  // one env's observation without comm
  std::vector<float> rewards_;
  std::vector<uint8_t> dones_;
  std::vector<uint8_t> wons_;
  std::vector<int32_t> lengths_;
  std::vector<int32_t> last_messages_;  // E x N (comm only)
};

}  // namespace mixture::envs
