// BcSampler: the behavioural-cloning minibatch schedule of spec §7.2 over demonstration
// trajectories. Each trajectory is cut into segments of ≤ segment_length steps; every segment has
// a stored initial hidden state (zeros at first, then the final state of the previous segment of
// its trajectory). An epoch advances a cursor per trajectory; each batch takes the next segment of
// B distinct unfinished trajectories drawn uniformly, and the epoch ends when ≤ B remain
// unfinished (a new one then starts). No torch; not thread-safe.
#pragma once

#include <cstdint>
#include <vector>

#include "common/rng.h"

namespace mixture::learner {

struct BcSegment {
  int trajectory = 0;
  int64_t first_step = 0;  // index into the flattened demonstration steps
  int length = 0;
  int segment = 0;         // global segment id (index of its stored hidden state)
  int next_segment = -1;   // global id of the trajectory's next segment, -1 if last
};

class BcSampler {
 public:
  // `lengths`: trajectory lengths in the order of the flattened demonstration steps.
  BcSampler(const std::vector<int>& lengths, int segment_length, int hidden_floats,
            uint64_t seed);

  int num_trajectories() const { return static_cast<int>(first_segment_.size()); }
  int num_segments() const { return static_cast<int>(segments_.size()); }

  // The next batch of `batch` segments (starts a new epoch when needed). Returns an empty vector
  // when there are not more than `batch` trajectories at all. `new_epoch` (optional) is set when
  // this call started a new epoch.
  std::vector<BcSegment> Next(int batch, bool* new_epoch = nullptr);
  // True when the current epoch has ≤ `batch` unfinished trajectories left.
  bool EpochDone(int batch) const { return unfinished_ <= batch; }
  void StartEpoch();

  // Stored initial hidden state of a segment (hidden_floats values).
  float* hidden(int segment) { return hidden_.data() + static_cast<size_t>(segment) * hidden_floats_; }
  int hidden_floats() const { return hidden_floats_; }
  // Epochs started so far.
  int64_t epochs() const { return epochs_; }

  void Reseed(uint64_t seed) { rng_.Seed(seed); }

  // Everything but the RNG (callers reseed it per iteration), for checkpoints.
  struct State {
    std::vector<int32_t> cursor;
    std::vector<float> hidden;
    int64_t epochs = 0;
  };
  State state() const { return {cursor_, hidden_, epochs_}; }
  // Returns false (changing nothing) if the sizes do not fit this sampler.
  bool Restore(const State& state);

 private:
  std::vector<BcSegment> segments_;
  std::vector<int> first_segment_;  // per trajectory
  std::vector<int> segment_count_;  // per trajectory
  std::vector<int> cursor_;         // per trajectory: next segment index within the trajectory
  std::vector<float> hidden_;
  int hidden_floats_;
  int unfinished_ = 0;
  int64_t epochs_ = 0;
  Rng rng_;
};

}  // namespace mixture::learner
