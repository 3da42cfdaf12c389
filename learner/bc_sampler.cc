#include "learner/bc_sampler.h"

#include <algorithm>

namespace mixture::learner {

BcSampler::BcSampler(const std::vector<int>& lengths, int segment_length, int hidden_floats,
                     uint64_t seed)
    : hidden_floats_(hidden_floats), rng_(seed) {
  int64_t step = 0;
  for (int k = 0; k < static_cast<int>(lengths.size()); ++k) {
    first_segment_.push_back(static_cast<int>(segments_.size()));
    int count = 0;
    for (int t = 0; t < lengths[k]; t += segment_length, ++count) {
      BcSegment s;
      s.trajectory = k;
      s.first_step = step + t;
      s.length = std::min(segment_length, lengths[k] - t);
      s.segment = static_cast<int>(segments_.size());
      s.next_segment = t + segment_length < lengths[k] ? s.segment + 1 : -1;
      segments_.push_back(s);
    }
    segment_count_.push_back(count);
    step += lengths[k];
  }
  hidden_.assign(static_cast<size_t>(segments_.size()) * hidden_floats_, 0.0f);
  cursor_.assign(lengths.size(), 0);
  StartEpoch();
  epochs_ = 0;
}

void BcSampler::StartEpoch() {
  std::fill(cursor_.begin(), cursor_.end(), 0);
  unfinished_ = 0;
  for (int c : segment_count_) unfinished_ += c > 0;
  ++epochs_;
}

std::vector<BcSegment> BcSampler::Next(int batch, bool* new_epoch) {
  if (new_epoch) *new_epoch = false;
  if (num_trajectories() <= batch) return {};
  if (EpochDone(batch)) {
    StartEpoch();
    if (new_epoch) *new_epoch = true;
  }
  std::vector<int> open;
  open.reserve(unfinished_);
  for (int k = 0; k < num_trajectories(); ++k) {
    if (cursor_[k] < segment_count_[k]) open.push_back(k);
  }
  // Partial Fisher-Yates: `batch` distinct unfinished trajectories, uniformly.
  std::vector<BcSegment> out;
  for (int i = 0; i < batch; ++i) {
    const int j = i + static_cast<int>(rng_.UniformInt(static_cast<uint32_t>(open.size() - i)));
    std::swap(open[i], open[j]);
    const int k = open[i];
    out.push_back(segments_[first_segment_[k] + cursor_[k]]);
    if (++cursor_[k] == segment_count_[k]) --unfinished_;
  }
  return out;
}

bool BcSampler::Restore(const State& state) {
  if (state.cursor.size() != cursor_.size() || state.hidden.size() != hidden_.size()) return false;
  cursor_ = state.cursor;
  hidden_ = state.hidden;
  epochs_ = state.epochs;
  unfinished_ = 0;
  for (size_t k = 0; k < cursor_.size(); ++k) unfinished_ += cursor_[k] < segment_count_[k];
  return true;
}

}  // namespace mixture::learner
