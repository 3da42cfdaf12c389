#include "actor/actor.h"

#include <chrono>
#include <map>
#include <memory>
#include <optional>
#include <utility>
#include <vector>

#include "common/clock.h"
#include "common/logging.h"
#include "common/dds/messages.h"
#include "common/dds/writer_pin.h"
#include "common/rng.h"
#include "core/policy_layout.h"
#include "actor/rollout_worker.h"
#include "model/compute_threads.h"

namespace mixture::actor {
namespace {

using Clock = std::chrono::steady_clock;

// One actor process: its DDS endpoints, the rollout worker and the counters its Metrics report.
// Not thread-safe (the role's one thread).
class Actor {
 public:
  explicit Actor(const ActorOptions& o) : o_(o), c_(o.config) {}
  // Creates the env spec, the DDS endpoints and the worker.
  Status Setup();
  bool Stopped() { return control_->Stopped(); }
  // Why Stopped() became true when it was no STOP: the Control topic failed (OK otherwise).
  const Status& ControlError() const { return control_->error(); }
  // Installs the newest valid weights among those waiting; a new version starts a new share.
  Status TakeWeights();
  bool HasWeights() const { return version_ >= 0; }
  bool SharePublished() const { return HasWeights() && steps_this_version_ >= budget_; }
  // A new replay (Trajectory reader) or learner (PolicyWeights writer) matched since the last
  // call: whatever was published to the old one is lost, so this version's share starts again
  // (docs/protocol.md, Faults and restarts).
  Status RenewShareOnNewPeer();
  // The learner repeated an online SampleRequest (it waited request_timeout for its batch) while
  // this version's share is published: what it needs was lost (throttled, evicted, or sent to a
  // replay that died), and no new version will come until it has it, so the share starts again.
  // Requests that fail dds::ValidateSampleRequest are skipped.
  Status RenewShareOnRepeatedRequest();
  // This version's share is published: waits (up to 100 ms) for the learner's next weights.
  Status WaitForNextVersion();
  // Waits (up to 200 ms) for the first weights, saying so every 5 s.
  Status WaitForFirstWeights();
  // Collects collect_steps team steps and publishes one chunk per env (retrying while the
  // replay's reader is full, unless stopped).
  Status CollectAndPublish();
  bool ReachedMaxChunks() const { return o_.max_chunks > 0 && chunks_ >= o_.max_chunks; }
  void PublishMetrics();
  void LogStop() const;

 private:
  const ActorOptions& o_;
  const core::TrainerConfig& c_;
  core::PolicyLayoutInfo layout_;
  dds::ChunkShape shape_;
  std::unique_ptr<dds::Participant> participant_;
  dds::Reader<mixture_msg_PolicyWeights> weights_reader_;
  dds::Reader<mixture_msg_SampleRequest> request_reader_;
  dds::Writer<mixture_msg_Trajectory> traj_writer_;
  dds::Writer<mixture_msg_Metrics> metrics_writer_;
  std::unique_ptr<dds::ControlWatcher> control_;
  std::unique_ptr<RolloutWorker> worker_;
  dds::DropCounter bad_weights_{"PolicyWeights"};
  dds::WriterPin<std::pair<int64_t, core::FlatWeights>> pin_{dds::kMaxWeightsVersionJump};
  dds::MetricsMessage metrics_{"actor", std::to_string(o_.actor_id)};
  int64_t version_ = -1;
  Clock::time_point start_;
  int64_t budget_ = 0;  // team steps per policy version
  int64_t seq_ = 0, steps_ = 0, chunks_ = 0, steps_this_version_ = 0, paced_version_ = -1;
  int peers_ = 0;  // replays and learners matched since the start
  std::map<int32_t, int64_t> seen_request_;  // the last online request id seen per learner
  int64_t renewed_shares_ = 0;
  bool reads_requests_ = false;
  double paced_ = 0;
  double blocked_ = 0;
  double first_weights_s_ = -1;  // seconds from start to the first weights (-1 before)
  Clock::time_point wait_log_;
  dds::Every metrics_due_{o_.metrics_period};
};

Status Actor::Setup() {
  ASSIGN_OR_RETURN(std::shared_ptr<const core::EnvSpec> spec, core::MakeEnvSpec(c_.preset));
  layout_ = core::PolicyLayout(*spec, c_.model);
  shape_ = dds::MakeChunkShape(*spec, c_.model.comm_size, c_.model.hidden, layout_.layout_hash);

  ASSIGN_OR_RETURN(participant_, dds::Participant::Create(o_.run.domain, dds::RunPartition(o_.run.run_id)));
  ASSIGN_OR_RETURN(weights_reader_, dds::Reader<mixture_msg_PolicyWeights>::Create(*participant_));
  // Permissions made before actors read SampleRequest refuse the reader: go on without renewals.
  if (auto r = dds::Reader<mixture_msg_SampleRequest>::Create(*participant_); r.ok()) {
    request_reader_ = std::move(*r);
    reads_requests_ = true;
  } else {
    LOG_WARN("actor {}: cannot read SampleRequest ({}): a repeated request will not renew this actor's "
             "share; make the run's certificates again with deploy/secure-run.sh", o_.actor_id,
             r.status().message());
  }
  ASSIGN_OR_RETURN(traj_writer_, dds::Writer<mixture_msg_Trajectory>::Create(*participant_));
  ASSIGN_OR_RETURN(metrics_writer_, dds::CreateMetricsWriter(*participant_));
  ASSIGN_OR_RETURN(control_, dds::ControlWatcher::Create(*participant_));

  worker_ = std::make_unique<RolloutWorker>(spec, c_.model, o_.num_envs, c_.segment_length,
                                            Rng::DeriveSeed(c_.seed, 1000 + o_.actor_id));
  start_ = Clock::now();
  budget_ = o_.steps_per_version > 0 ? o_.steps_per_version : c_.rollout_steps;
  wait_log_ = Clock::now();
  return Status::Ok();
}

Status Actor::TakeWeights() {
  RETURN_IF_ERROR(weights_reader_
                      .Take(8, [&](const mixture_msg_PolicyWeights& m, const dds::SampleInfo& info) {
                        if (!info.valid_data) return;
                        Status st = dds::ValidateWeights(m, layout_.layout_hash, layout_.num_values);
                        if (!st.ok()) return bad_weights_.Drop("learner", st);
                        // The newest sample of the pinned learner writer wins.
                        pin_.Offer(info, m.version, [&] {
                          core::FlatWeights w;
                          w.layout_hash = m.layout_hash;
                          w.values = dds::CopyOut<float>(m.values);
                          return std::make_pair(m.version, std::move(w));
                        });
                      })
                      .status());
  std::optional<std::pair<int64_t, core::FlatWeights>> got = pin_.Resolve(weights_reader_);
  if (pin_.first_refusal()) {
    LOG_WARN("actor {}: refused PolicyWeights of another writer than the learner's, or a version "
             "jump (counted as refused_weights)", o_.actor_id);
  }
  // A lower version than ours means the learner was restarted from its checkpoint: follow it.
  if (got && got->first != version_) {
    const int64_t newest = got->first;
    RETURN_IF_ERROR(worker_->SetWeights(got->second, newest));
    if (version_ < 0) {
      first_weights_s_ = SecondsSince(start_);
      LOG_INFO("actor {}: first weights (version {}) after {:.2f} s", o_.actor_id, newest, SecondsSince(start_));
    }
    version_ = newest;
  }
  if (version_ != paced_version_) {
    paced_version_ = version_;
    steps_this_version_ = 0;
  }
  return Status::Ok();
}

Status Actor::RenewShareOnNewPeer() {
  ASSIGN_OR_RETURN(const int replays, traj_writer_.TotalMatchedReaders());
  ASSIGN_OR_RETURN(const int learners, weights_reader_.TotalMatchedWriters());
  if (replays + learners == peers_) return Status::Ok();
  if (peers_ > 0 && steps_this_version_ > 0) {
    LOG_INFO("actor {}: a new replay or learner joined: version {}'s share starts again ({} team "
             "steps sent before)", o_.actor_id, version_, steps_this_version_);
  }
  peers_ = replays + learners;
  steps_this_version_ = 0;
  return Status::Ok();
}

Status Actor::RenewShareOnRepeatedRequest() {
  if (!reads_requests_) return Status::Ok();
  bool repeated = false;
  int64_t wanted = -1;
  RETURN_IF_ERROR(request_reader_
                      .Take(16, [&](const mixture_msg_SampleRequest& r, const dds::SampleInfo& info) {
                        if (!info.valid_data || !dds::ValidateSampleRequest(r).ok() ||
                            r.table != mixture_msg_TABLE_ONLINE) {
                          return;  // an invalid request is the replay's to count
                        }
                        auto [it, fresh] = seen_request_.emplace(r.learner_id, r.request_id);
                        if (!fresh && it->second == r.request_id) {
                          repeated = true;
                          wanted = r.current_version;
                        }
                        it->second = r.request_id;
                      })
                      .status());
  if (!repeated || !SharePublished()) return Status::Ok();
  ++renewed_shares_;
  LOG_INFO("actor {}: the learner repeated its request for version {}: version {}'s share starts "
           "again ({} team steps sent before)", o_.actor_id, wanted, version_, steps_this_version_);
  steps_this_version_ = 0;
  return Status::Ok();
}

Status Actor::WaitForNextVersion() {
  const auto t0 = Clock::now();
  bool ready = false;
  RETURN_IF_ERROR(weights_reader_.Wait(DDS_MSECS(100), &ready));
  paced_ += SecondsSince(t0);
  if (metrics_due_.Due()) PublishMetrics();
  return Status::Ok();
}

Status Actor::WaitForFirstWeights() {
  bool ready = false;
  RETURN_IF_ERROR(weights_reader_.Wait(DDS_MSECS(200), &ready));
  if (SecondsSince(wait_log_) > 5) {
    LOG_INFO("actor {}: waiting for the learner's weights on run {}", o_.actor_id, o_.run.run_id);
    wait_log_ = Clock::now();
  }
  if (metrics_due_.Due()) PublishMetrics();
  return Status::Ok();
}

Status Actor::CollectAndPublish() {
  std::vector<core::TrajectoryChunk> batch = worker_->Collect(o_.collect_steps);
  for (const auto& chunk : batch) {
    mixture_msg_Trajectory msg;
    dds::ToMessage(chunk, o_.actor_id, seq_++, shape_, &msg);
    const auto t0 = Clock::now();
    // The replay's reader may be full (backpressure): keep trying unless stopped.
    const Status st = traj_writer_.WriteRetrying(msg, [&] { return control_->Stopped(); });
    if (!st.ok() && st.code() != StatusCode::kDeadlineExceeded) return st;
    blocked_ += SecondsSince(t0);
    steps_ += chunk.length;
    steps_this_version_ += chunk.length;
    ++chunks_;
    if (metrics_due_.Due()) PublishMetrics();
  }
  return Status::Ok();
}

void Actor::PublishMetrics() {
  const double wall = SecondsSince(start_);
  metrics_.Set("policy_version", static_cast<double>(version_))
      .Set("env_steps", static_cast<double>(steps_))
      .Set("chunks", static_cast<double>(chunks_))
      .Set("steps_per_second", wall > 0 ? steps_ / wall : 0)
      .Set("blocked_seconds", blocked_)
      .Set("paced_seconds", paced_)
      .Set("dropped_weights", static_cast<double>(bad_weights_.total()))
      .Set("refused_weights", static_cast<double>(pin_.refused()))
      .Set("refused_control", static_cast<double>(control_->refused()))
      .Set("first_weights_seconds", first_weights_s_)
      .Set("renewed_shares", static_cast<double>(renewed_shares_))
      .Set("envs", o_.num_envs);
  (void)metrics_writer_.Write(metrics_.Build(chunks_));
}

void Actor::LogStop() const {
  LOG_INFO("actor {}: stopping after {} chunks, {} team steps", o_.actor_id, chunks_, steps_);
}

}  // namespace

// Steps: (1) take the newest weights, and start a new share when a new replay or learner
// matched or the learner repeated its request, (2) wait while this version's share is published or before the first weights,
// (3) collect and publish one chunk per env, (4) after STOP or max_chunks, publish the last
// metrics.
Status RunActor(const ActorOptions& o) {
  dds::InstallStopSignals();
  model::SetComputeThreads(1, 1);
  Actor actor(o);
  RETURN_IF_ERROR(actor.Setup());
  while (!actor.Stopped()) {
    RETURN_IF_ERROR(actor.TakeWeights());
    RETURN_IF_ERROR(actor.RenewShareOnNewPeer());
    RETURN_IF_ERROR(actor.RenewShareOnRepeatedRequest());
    if (actor.SharePublished()) {
      RETURN_IF_ERROR(actor.WaitForNextVersion());
      continue;
    }
    if (!actor.HasWeights()) {
      RETURN_IF_ERROR(actor.WaitForFirstWeights());
      continue;
    }
    RETURN_IF_ERROR(actor.CollectAndPublish());
    if (actor.ReachedMaxChunks()) break;
  }
  actor.PublishMetrics();
  actor.LogStop();
  return actor.ControlError();
}

}  // namespace mixture::actor
