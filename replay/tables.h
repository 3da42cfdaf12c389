// The replay's two tables (design §2). The online table is a FIFO of trajectory chunks bounded
// in team steps: inserting past the capacity evicts the oldest chunks, and chunks produced by
// policies more than `max_policy_lag` versions behind the learner are dropped on sampling.
// Every eviction and drop is counted. The expert table holds demonstration episodes (the demo
// file loaded at start plus live Demonstration samples). Neither is thread-safe.
#pragma once

#include <cstdint>
#include <deque>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "demo.pb.h"
#include "core/trajectory.h"

namespace mixture::replay {

struct OnlineStats {
  int64_t inserted_chunks = 0, inserted_steps = 0;
  int64_t sampled_chunks = 0, sampled_steps = 0;
  int64_t evicted_chunks = 0, evicted_steps = 0;  // over capacity
  int64_t stale_chunks = 0, stale_steps = 0;      // older than max_policy_lag
};

class OnlineTable {
 public:
  OnlineTable(int64_t capacity_steps, int64_t max_policy_lag);

  void Insert(core::TrajectoryChunk chunk);
  // Drops chunks older than current_version - max_policy_lag.
  void DropStale(int64_t current_version);
  // Removes the oldest chunks, each of version >= min_version, until they hold at least
  // `team_steps` steps; empty (nothing removed) when the table holds fewer.
  std::vector<core::TrajectoryChunk> Sample(int64_t team_steps, int64_t min_version);

  int64_t size_steps() const { return steps_; }
  // Team steps in chunks of version >= min_version (what a request for that version can take).
  int64_t StepsAtLeast(int64_t min_version) const;
  int64_t size_chunks() const { return static_cast<int64_t>(chunks_.size()); }
  int64_t capacity_steps() const { return capacity_; }
  int64_t max_policy_lag() const { return max_lag_; }
  const OnlineStats& stats() const { return stats_; }

 private:
  int64_t capacity_, max_lag_;
  std::deque<core::TrajectoryChunk> chunks_;
  int64_t steps_ = 0;
  OnlineStats stats_;
};

// Append-only (a learner asks for the episodes from index n on): episodes are never removed
// or reordered. An episode with an origin (a live sample, "<source_id>:<episode>") is added
// only once: Add returns false, adding nothing, for an origin the table already holds (a
// publisher's transient-local samples are delivered again after a replay restart).
// Bounded: at most kMaxEpisodes episodes and kMaxSteps team steps (a demonstration file or a
// live publisher cannot grow the replay without limit); and a live source (an origin
// "<source_id>:<episode>") at most kMaxEpisodesPerSource episodes.
class ExpertTable {
 public:
  static constexpr size_t kMaxEpisodes = 100000;
  static constexpr int64_t kMaxSteps = 20000000;
  static constexpr int64_t kMaxEpisodesPerSource = 10000;
  enum class Added { kYes, kDuplicate, kFull };
  Added Add(proto::DemoEpisode episode);
  bool Has(const std::string& origin) const { return origins_.count(origin) > 0; }
  const std::vector<proto::DemoEpisode>& episodes() const { return episodes_; }
  int64_t steps() const { return steps_; }

 private:
  std::vector<proto::DemoEpisode> episodes_;
  std::set<std::string> origins_;
  std::map<std::string, int64_t> per_source_;  // live episodes by source id (origin's first part)
  int64_t steps_ = 0;
};

// Rate limiting between actors and the learner: sampling waits until the online table holds
// `min_fill_steps`; once `max_inserts_per_sample` team steps were inserted since the last
// sample, further chunks are refused (the replay counts them as throttled) until the learner
// samples again — but only while the table already holds a whole batch of the versions the
// learner's next request will accept (the replay's Ingest). Memory stays bounded whatever the actors' speed. (Leaving samples in the
// keep-all DDS reader instead stalls every other topic of the replay's participant in
// Cyclone 0.10 — measured, see docs/protocol.md — so the actors are paced at the source:
// a bounded number of team steps per policy version.)
class RateLimiter {
 public:
  RateLimiter(int64_t min_fill_steps, int64_t max_inserts_per_sample);
  bool CanSample(int64_t fill_steps) const { return fill_steps >= min_fill_; }
  bool CanInsert() const { return since_sample_ < max_inserts_; }
  void Inserted(int64_t steps) { since_sample_ += steps; }
  void Sampled() { since_sample_ = 0; }
  int64_t inserted_since_sample() const { return since_sample_; }

 private:
  int64_t min_fill_, max_inserts_;
  int64_t since_sample_ = 0;
};

}  // namespace mixture::replay
