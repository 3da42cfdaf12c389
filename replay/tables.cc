#include "replay/tables.h"

#include <utility>

namespace mixture::replay {

OnlineTable::OnlineTable(int64_t capacity_steps, int64_t max_policy_lag)
    : capacity_(capacity_steps), max_lag_(max_policy_lag) {}

void OnlineTable::Insert(core::TrajectoryChunk chunk) {
  ++stats_.inserted_chunks;
  stats_.inserted_steps += chunk.length;
  steps_ += chunk.length;
  chunks_.push_back(std::move(chunk));
  while (steps_ > capacity_ && chunks_.size() > 1) {
    ++stats_.evicted_chunks;
    stats_.evicted_steps += chunks_.front().length;
    steps_ -= chunks_.front().length;
    chunks_.pop_front();
  }
}

void OnlineTable::DropStale(int64_t current_version) {
  const int64_t oldest = current_version - max_lag_;
  for (auto it = chunks_.begin(); it != chunks_.end();) {
    if (it->policy_version < oldest) {
      ++stats_.stale_chunks;
      stats_.stale_steps += it->length;
      steps_ -= it->length;
      it = chunks_.erase(it);
    } else {
      ++it;
    }
  }
}

int64_t OnlineTable::StepsAtLeast(int64_t min_version) const {
  int64_t steps = 0;
  for (const auto& c : chunks_) {
    if (c.policy_version >= min_version) steps += c.length;
  }
  return steps;
}

std::vector<core::TrajectoryChunk> OnlineTable::Sample(int64_t team_steps, int64_t min_version) {
  int64_t have = 0;
  size_t n = 0;
  for (; n < chunks_.size() && have < team_steps; ++n) {
    if (chunks_[n].policy_version >= min_version) have += chunks_[n].length;
  }
  std::vector<core::TrajectoryChunk> out;
  if (have < team_steps) return out;
  // Take the eligible chunks among the first n; older-version ones stay for DropStale.
  std::deque<core::TrajectoryChunk> rest;
  for (size_t i = 0; i < chunks_.size(); ++i) {
    if (i < n && chunks_[i].policy_version >= min_version) {
      steps_ -= chunks_[i].length;
      ++stats_.sampled_chunks;
      stats_.sampled_steps += chunks_[i].length;
      out.push_back(std::move(chunks_[i]));
    } else {
      rest.push_back(std::move(chunks_[i]));
    }
  }
  chunks_ = std::move(rest);
  return out;
}

ExpertTable::Added ExpertTable::Add(proto::DemoEpisode episode) {
  const std::string& origin = episode.origin();
  if (!origin.empty() && origins_.count(origin)) return Added::kDuplicate;
  if (episodes_.size() >= kMaxEpisodes || steps_ + episode.length() > kMaxSteps) return Added::kFull;
  if (!origin.empty()) {
    const std::string source = origin.substr(0, origin.find(':'));
    if (per_source_[source] >= kMaxEpisodesPerSource) return Added::kFull;
    ++per_source_[source];
    origins_.insert(origin);
  }
  steps_ += episode.length();
  episodes_.push_back(std::move(episode));
  return Added::kYes;
}

RateLimiter::RateLimiter(int64_t min_fill_steps, int64_t max_inserts_per_sample)
    : min_fill_(min_fill_steps), max_inserts_(max_inserts_per_sample) {}

}  // namespace mixture::replay
