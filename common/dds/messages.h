// Conversions between the IDL messages (idl/mixture.idl) and the in-memory types the roles
// work with, and the validation every received sample goes through: sizes against the env
// spec and the policy layout, versions, finite values, ranges. A sample that fails is dropped
// by the caller and counted (DropCounter), never trusted.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "common/dds/dds.h"
#include "common/status.h"
#include "demo.pb.h"
#include "envs/demos/demo_io.h"
#include "core/env_spec.h"
#include "core/flat_weights.h"
#include "core/trajectory.h"

namespace mixture::dds {

// What a valid Trajectory of this run looks like.
struct ChunkShape {
  std::string preset;
  uint64_t layout_hash = 0;
  int num_agents = 0;
  int obs_size = 0;     // team observation size (with comm when comm_size > 0)
  int hidden = 0;
  int comm_size = 0;
  std::vector<int> num_actions;  // per agent
  int max_length = 1 << 16;      // bound on T
};
ChunkShape MakeChunkShape(const core::EnvSpec& spec, int comm_size, int hidden,
                          uint64_t layout_hash);

// The message view of `chunk` borrows its arrays: `chunk` must outlive `*msg` and its writes.
void ToMessage(const core::TrajectoryChunk& chunk, int32_t actor_id, int64_t seq,
               const ChunkShape& shape, mixture_msg_Trajectory* msg);
// Validates and copies. The error names the first field that is wrong.
Status ValidateTrajectory(const mixture_msg_Trajectory& msg, const ChunkShape& shape);
core::TrajectoryChunk FromMessage(const mixture_msg_Trajectory& msg);

// PolicyWeights: borrowed view; validation checks hash, size and finiteness.
void ToMessage(const core::FlatWeights& weights, int64_t version, int64_t iteration,
               int64_t env_steps, const std::string& preset, mixture_msg_PolicyWeights* msg);
Status ValidateWeights(const mixture_msg_PolicyWeights& msg, uint64_t layout_hash,
                       size_t num_values);

// SampleRequest: team_steps is at most this (core/trainer_config.cc's bound on rollout_steps,
// what a learner asks for per iteration).
inline constexpr int64_t kMaxRequestTeamSteps = int64_t{1} << 22;
// What every request a learner sends satisfies (learner/learner_service.cc): learner_id >= 0,
// request_id >= 1, table a Table value, team_steps in [0, kMaxRequestTeamSteps],
// current_version >= 0, min_policy_version in [0, current_version], and for TABLE_EXPERT
// first_episode >= 0 (TABLE_ONLINE ignores it). The error names the first field that is wrong.
Status ValidateSampleRequest(const mixture_msg_SampleRequest& msg);
// Control: command a Command value, generation > 0 (the orchestrator sends its wall clock in ns).
Status ValidateControl(const mixture_msg_Control& msg);

// Demonstration episodes (borrowed view / validated copy against the run's demo header).
// A live sample is identified by its origin "<source_id>:<episode>" (DemoEpisode.origin).
std::string DemoOrigin(int32_t source_id, int64_t episode);
// Parses an origin written by DemoOrigin; false for "" (an episode read from a file) or any
// other text.
bool ParseDemoOrigin(const std::string& origin, int32_t* source_id, int64_t* episode);
// A live sample of source `source_id` (a publisher).
void ToMessage(const proto::DemoEpisode& episode, int32_t source_id, int64_t index,
               const proto::DemoHeader& header, mixture_msg_Demonstration* msg);
// A stored episode (the replay's expert table, into a SampleBatch): source_id / episode carry
// the episode's origin, or -1 / `index` when it has none.
void ToMessageWithOrigin(const proto::DemoEpisode& episode, int64_t index,
                         const proto::DemoHeader& header, mixture_msg_Demonstration* msg);
// The copy's origin is DemoOrigin(source_id, episode) when both are >= 0, else empty.
StatusOr<proto::DemoEpisode> FromMessage(const mixture_msg_Demonstration& msg,
                                         const proto::DemoHeader& header);

// Counts rejected samples per source and logs the first rejection of each source once.
class DropCounter {
 public:
  // At most this many sources are counted apart; drops of further sources count under "others".
  static constexpr size_t kMaxSources = 256;
  static constexpr const char* kOtherSources = "others";
  explicit DropCounter(std::string what) : what_(std::move(what)) {}
  void Drop(const std::string& source, const Status& why);
  int64_t total() const { return total_; }
  const std::map<std::string, int64_t>& by_source() const { return by_source_; }

 private:
  std::string what_;
  int64_t total_ = 0;
  std::map<std::string, int64_t> by_source_;
};

// A Metrics sample under construction (owns its strings).
class MetricsMessage {
 public:
  MetricsMessage(const std::string& role, const std::string& id);
  MetricsMessage& Set(const std::string& name, double value);
  // Fills the message (valid while this object lives and is not changed).
  const mixture_msg_Metrics& Build(int64_t step);

 private:
  std::string role_, source_;
  std::vector<mixture_msg_Metric> values_;
  mixture_msg_Metrics msg_{};
};

// name -> value of a received Metrics sample.
std::map<std::string, double> MetricValues(const mixture_msg_Metrics& msg);

}  // namespace mixture::dds
