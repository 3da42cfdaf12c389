// TrajectoryChunk: one env copy's part of a rollout — whole episodes, team-step major — as plain
// arrays (no torch), the unit that rollout workers hand to the learner and that the distributed
// runtime ships. Segments (≤ segment_length steps, never crossing an episode start) carry the
// rollout-time hidden state of every agent at their first step.
#pragma once

#include <cstdint>
#include <vector>

namespace mixture::core {

struct TrajectoryChunk {
  int32_t env_index = 0;
  int64_t policy_version = 0;
  int32_t length = 0;                   // T team steps
  std::vector<float> obs;               // T x F (the VectorEnv row of each step)
  std::vector<int32_t> actions;         // T x N env actions
  std::vector<int32_t> messages;        // T x N discrete messages (comm wrapper only)
  std::vector<float> log_probs;         // T x N behaviour log-probabilities
  std::vector<float> env_rewards;       // T x N environment rewards
  std::vector<uint8_t> terminals;       // T: 1 on the last step of each episode
  std::vector<int32_t> segment_starts;  // step offsets, increasing, first is 0
  std::vector<float> segment_hidden;    // S x N x H hidden state at each segment start
  std::vector<int32_t> episode_lengths; // of the episodes in this chunk, in order
  std::vector<uint8_t> episode_won;
};

// Segment starts for a stream of episodes with the given terminal flags (§7.1): a segment starts
// at step 0, after every terminal step, and `segment_length` steps after the previous start.
std::vector<int32_t> SegmentStarts(const std::vector<uint8_t>& terminals, int segment_length);

}  // namespace mixture::core
