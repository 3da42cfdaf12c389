#include "replay/service.h"

#include <algorithm>
#include <chrono>
#include <map>
#include <optional>
#include <set>
#include <vector>

#include "common/logging.h"
#include "common/dds/messages.h"
#include "common/dds/writer_pin.h"
#include "envs/demos/demo_io.h"
#include "core/policy_layout.h"
#include "replay/tables.h"

namespace mixture::replay {
namespace {

using Clock = std::chrono::steady_clock;

struct Pending {
  mixture_msg_SampleRequest request{};
  bool active = false;
};

// One replay process: the tables and the rate limiter, its DDS endpoints, the pending request
// and last batch of each learner, and the counters its Metrics report. Not thread-safe (the
// role's one thread).
class Replay {
 public:
  explicit Replay(const ReplayOptions& o)
      : o_(o),
        c_(o.config),
        online_(o.capacity_steps > 0 ? o.capacity_steps : 4LL * c_.rollout_steps, o.max_policy_lag),
        limiter_(c_.rollout_steps,
                 o.max_inserts_per_sample > 0 ? o.max_inserts_per_sample : 2LL * c_.rollout_steps) {}
  // Creates the env spec, loads the demo file into the expert table and creates the DDS
  // endpoints.
  Status Setup();
  bool Stopped() { return control_->Stopped(); }
  // Why Stopped() became true when it was no STOP: the Control topic failed (OK otherwise).
  const Status& ControlError() const { return control_->error(); }
  // Live demonstrations into the expert table (new episodes only).
  Status TakeDemonstrations();
  // The version of the newest weights of the pinned learner writer (chunks tagged with a later
  // version are refused).
  Status TakeWeightsVersion();
  // Trajectories into the online table while the rate limiter allows; true when any arrived.
  StatusOr<bool> TakeTrajectories();
  // The learners' new requests (older ids than the last answered one are ignored; invalid ones
  // dropped and counted in dropped_invalid).
  Status TakeRequests();
  // Answers every pending request that can be answered now; true when any batch went out.
  StatusOr<bool> AnswerRequests();
  bool MetricsDue() { return metrics_due_.Due(); }
  void PublishMetrics();
  // Nothing came in or went out: waits up to 2 ms for a request.
  Status WaitForRequests();
  void LogStop() const;

 private:
  Status LoadDemoFile(const std::shared_ptr<const core::EnvSpec>& spec);
  void TakeDemonstration(const mixture_msg_Demonstration& m);
  // A trajectory sample without data: its writer may be gone (a lost actor).
  void NoteWriterGone(const mixture_msg_Trajectory& m, const dds::SampleInfo& info);
  void Ingest(const mixture_msg_Trajectory& m);
  // The batch for `learner_id`'s pending request, written; false (request kept) when the online
  // table cannot give one yet.
  StatusOr<bool> Answer(int32_t learner_id, Pending* p);
  // Episodes [first_episode, end) of the append-only expert table (none: an empty batch).
  void FillExpertBatch(const mixture_msg_SampleRequest& r,
                       std::vector<mixture_msg_Demonstration>* demo_msgs,
                       mixture_msg_SampleBatch* batch) const;
  void FillChunks(const std::vector<core::TrajectoryChunk>& chunks,
                  std::vector<mixture_msg_Trajectory>* chunk_msgs, mixture_msg_SampleBatch* batch,
                  bool track_lag);

  const ReplayOptions& o_;
  const core::TrainerConfig& c_;
  dds::ChunkShape shape_;
  OnlineTable online_;
  RateLimiter limiter_;
  ExpertTable expert_;
  proto::DemoHeader header_;
  std::unique_ptr<dds::Participant> participant_;
  dds::Reader<mixture_msg_Trajectory> traj_reader_;
  dds::Reader<mixture_msg_Demonstration> demo_reader_;
  dds::Reader<mixture_msg_SampleRequest> request_reader_;
  dds::Reader<mixture_msg_PolicyWeights> weights_reader_;
  dds::Writer<mixture_msg_SampleBatch> batch_writer_;
  dds::Writer<mixture_msg_Metrics> metrics_writer_;
  std::unique_ptr<dds::ControlWatcher> control_;

  dds::DropCounter bad_chunks_{"Trajectory"}, bad_demos_{"Demonstration"}, bad_weights_{"PolicyWeights"};
  dds::DropCounter bad_requests_{"SampleRequest"};
  dds::WriterPin<int64_t> weights_pin_{dds::kMaxWeightsVersionJump};
  int64_t newest_weights_ = -1;  // version of the pinned learner's newest weights (-1: none yet)
  int64_t refused_chunks_ = 0, refused_steps_ = 0;
  int64_t num_values_ = 0;
  dds::MetricsMessage metrics_{"replay", "0"};
  std::map<int32_t, Pending> pending_;   // per learner
  std::map<int32_t, int64_t> answered_;  // last request id answered per learner
  // The last online batch per learner: a learner repeats a request whose batch it did not
  // get (lost or late), and gets the same chunks again instead of fresh ones.
  std::map<int32_t, std::vector<core::TrajectoryChunk>> last_batch_;
  int64_t resent_ = 0;
  std::set<int32_t> live_actors_, lost_actors_;
  std::map<int32_t, int64_t> last_seq_;
  int64_t throttled_chunks_ = 0, throttled_steps_ = 0;
  int64_t live_episodes_ = 0, live_rejected_ = 0, live_duplicates_ = 0;
  int64_t lost_events_ = 0, batches_ = 0, bytes_in_ = 0, steps_in_ = 0, current_version_ = 0;
  double max_lag_seen_ = -1;  // -1 before the first online batch
  Clock::time_point start_;
  dds::Every metrics_due_{o_.metrics_period};
  Clock::time_point rate_start_;
  int64_t rate_steps_ = 0, rate_bytes_ = 0;
  double steps_per_s_ = 0, mb_per_s_ = 0;
};

Status Replay::Setup() {
  ASSIGN_OR_RETURN(std::shared_ptr<const core::EnvSpec> spec, core::MakeEnvSpec(c_.preset));
  const core::PolicyLayoutInfo layout = core::PolicyLayout(*spec, c_.model);
  shape_ = dds::MakeChunkShape(*spec, c_.model.comm_size, c_.model.hidden, layout.layout_hash);
  num_values_ = layout.num_values;
  RETURN_IF_ERROR(LoadDemoFile(spec));

  ASSIGN_OR_RETURN(participant_, dds::Participant::Create(o_.run.domain, dds::RunPartition(o_.run.run_id)));
  ASSIGN_OR_RETURN(traj_reader_, dds::Reader<mixture_msg_Trajectory>::Create(*participant_));
  ASSIGN_OR_RETURN(demo_reader_, dds::Reader<mixture_msg_Demonstration>::Create(*participant_));
  ASSIGN_OR_RETURN(request_reader_, dds::Reader<mixture_msg_SampleRequest>::Create(*participant_));
  ASSIGN_OR_RETURN(weights_reader_, dds::Reader<mixture_msg_PolicyWeights>::Create(*participant_));
  ASSIGN_OR_RETURN(batch_writer_, dds::Writer<mixture_msg_SampleBatch>::Create(*participant_));
  ASSIGN_OR_RETURN(metrics_writer_, dds::CreateMetricsWriter(*participant_));
  ASSIGN_OR_RETURN(control_, dds::ControlWatcher::Create(*participant_));
  start_ = Clock::now();
  rate_start_ = Clock::now();
  return Status::Ok();
}

Status Replay::LoadDemoFile(const std::shared_ptr<const core::EnvSpec>& spec) {
  int64_t file_duplicates = 0;
  header_ = envs::MakeDemoHeader(*spec, proto::DEMO_SOURCE_UNKNOWN, "live", 0, c_.model.comm_size);
  if (o_.demo_file.empty()) return Status::Ok();
  ASSIGN_OR_RETURN(envs::Demonstrations demos, envs::ReadDemoFile(o_.demo_file, spec.get()));
  header_ = demos.header;
  for (auto& e : demos.episodes) {
    const ExpertTable::Added added = expert_.Add(std::move(e));
    if (added == ExpertTable::Added::kFull) {
      return FailedPreconditionError(o_.demo_file + ": more than the expert table's bound (" +
                                    std::to_string(ExpertTable::kMaxEpisodes) + " episodes, " +
                                    std::to_string(ExpertTable::kMaxSteps) + " team steps)");
    }
    if (added == ExpertTable::Added::kDuplicate) ++file_duplicates;
  }
  if (file_duplicates > 0) LOG_WARN("replay: {} repeated episodes of {} left out", file_duplicates, o_.demo_file);
  LOG_INFO("replay: expert table holds {} episodes, {} steps from {}", expert_.episodes().size(),
           expert_.steps(), o_.demo_file);
  return Status::Ok();
}

Status Replay::TakeDemonstrations() {
  return demo_reader_
      .Take(64, [&](const mixture_msg_Demonstration& m, const dds::SampleInfo& info) {
        if (info.valid_data) TakeDemonstration(m);
      })
      .status();
}

void Replay::TakeDemonstration(const mixture_msg_Demonstration& m) {
  const std::string source = "demo source " + std::to_string(m.source_id);
  if (m.source_id < 0 || m.episode < 0) {
    ++live_rejected_;
    return bad_demos_.Drop(source, InvalidArgumentError("negative source_id or episode"));
  }
  auto e = dds::FromMessage(m, header_);
  if (!e.ok()) {
    ++live_rejected_;
    return bad_demos_.Drop(source, e.status());
  }
  const std::string origin = e->origin();
  const ExpertTable::Added added = expert_.Add(std::move(*e));
  if (added == ExpertTable::Added::kDuplicate) {
    ++live_duplicates_;  // delivered again (a transient-local replay)
    return;
  }
  if (added == ExpertTable::Added::kFull) {
    ++live_rejected_;
    return bad_demos_.Drop(source, FailedPreconditionError("the expert table is full for this source"));
  }
  if (live_episodes_++ == 0 || live_episodes_ % 100 == 0) {
    LOG_INFO("replay: live demonstration {} added (expert table: {} episodes, {} steps)",
             origin, expert_.episodes().size(), expert_.steps());
  }
}

Status Replay::TakeWeightsVersion() {
  RETURN_IF_ERROR(weights_reader_
                      .Take(8, [&](const mixture_msg_PolicyWeights& m, const dds::SampleInfo& info) {
                        if (!info.valid_data) return;
                        Status st = dds::ValidateWeights(m, shape_.layout_hash, num_values_);
                        if (!st.ok()) return bad_weights_.Drop("learner", st);
                        weights_pin_.Offer(info, m.version, [&] { return m.version; });
                      })
                      .status());
  if (std::optional<int64_t> v = weights_pin_.Resolve(weights_reader_)) newest_weights_ = *v;
  if (weights_pin_.first_refusal()) {
    LOG_WARN("replay: refused PolicyWeights of another writer than the learner's, or a version jump "
             "(counted as refused_weights)");
  }
  return Status::Ok();
}

StatusOr<bool> Replay::TakeTrajectories() {
  RETURN_IF_ERROR(TakeWeightsVersion());  // first: an actor's chunk follows the weights it used
  ASSIGN_OR_RETURN(int n, traj_reader_.Take(32, [&](const mixture_msg_Trajectory& m,
                                                    const dds::SampleInfo& info) {
    if (!info.valid_data) return NoteWriterGone(m, info);
    Ingest(m);
  }));
  return n > 0;
}

void Replay::NoteWriterGone(const mixture_msg_Trajectory& m, const dds::SampleInfo& info) {
  if (info.writer_gone && live_actors_.erase(m.actor_id)) {
    lost_actors_.insert(m.actor_id);
    ++lost_events_;
    LOG_WARN("replay: lost actor {} (its writer is gone; training continues)", m.actor_id);
  }
}

void Replay::Ingest(const mixture_msg_Trajectory& m) {
  const std::string source = "actor " + std::to_string(m.actor_id);
  Status st = dds::ValidateTrajectory(m, shape_);
  if (!st.ok()) return bad_chunks_.Drop(source, st);
  // No learner published that version: more than kChunkVersionSlack ahead of the newest weights
  // this replay has (the newest may still be on their way here while the actors already use
  // them: the weights come in many fragments, chunks in between).
  if (m.policy_version > newest_weights_ + dds::kChunkVersionSlack) {
    if (refused_chunks_++ == 0) {
      LOG_WARN("replay: refused a chunk of {} tagged with version {}, ahead of the newest weights ({}) "
               "(counted as refused_chunks)", source, m.policy_version, newest_weights_);
    }
    refused_steps_ += m.length;
    return;
  }
  if (live_actors_.insert(m.actor_id).second) {
    if (lost_actors_.erase(m.actor_id)) LOG_INFO("replay: actor {} is back", m.actor_id);
    else LOG_INFO("replay: actor {} joined", m.actor_id);
  }
  last_seq_[m.actor_id] = m.seq;
  // Throttled only once the learner's next request can be answered: counting every stored step
  // instead let the surplus of the previous version (dropped as stale at that request) crowd
  // out the next version's chunks at lag 0, and the learner waited for them forever.
  const int64_t next_min = std::max(current_version_, newest_weights_) - online_.max_policy_lag();
  if (!limiter_.CanInsert() && online_.StepsAtLeast(next_min) >= c_.rollout_steps) {
    ++throttled_chunks_;  // the learner is not keeping up: bounded, counted
    throttled_steps_ += m.length;
    return;
  }
  const int64_t bytes = 4LL * (m.obs._length + m.log_probs._length + m.env_rewards._length +
                               m.segment_hidden._length + m.actions._length +
                               m.messages._length) + m.terminals._length;
  bytes_in_ += bytes;
  rate_bytes_ += bytes;
  steps_in_ += m.length;
  rate_steps_ += m.length;
  limiter_.Inserted(m.length);
  online_.Insert(dds::FromMessage(m));
}

Status Replay::TakeRequests() {
  return request_reader_
      .Take(16, [&](const mixture_msg_SampleRequest& r, const dds::SampleInfo& info) {
        if (!info.valid_data) return;
        if (Status st = dds::ValidateSampleRequest(r); !st.ok()) {
          return bad_requests_.Drop("learner " + std::to_string(r.learner_id), st);
        }
        auto it = answered_.find(r.learner_id);
        if (it != answered_.end() && r.request_id < it->second) return;
        pending_[r.learner_id].request = r;
        pending_[r.learner_id].active = true;
      })
      .status();
}

StatusOr<bool> Replay::AnswerRequests() {
  bool any = false;
  for (auto& [learner_id, p] : pending_) {
    if (!p.active) continue;
    ASSIGN_OR_RETURN(bool sent, Answer(learner_id, &p));
    any = any || sent;
  }
  return any;
}

StatusOr<bool> Replay::Answer(int32_t learner_id, Pending* p) {
  const mixture_msg_SampleRequest& r = p->request;
  mixture_msg_SampleBatch batch{};
  batch.learner_id = learner_id;
  batch.request_id = r.request_id;
  batch.table = r.table;
  std::vector<mixture_msg_Demonstration> demo_msgs;
  std::vector<core::TrajectoryChunk> chunks;
  std::vector<mixture_msg_Trajectory> chunk_msgs;
  if (r.table == mixture_msg_TABLE_EXPERT) {
    FillExpertBatch(r, &demo_msgs, &batch);
  } else if (answered_.count(learner_id) && answered_[learner_id] == r.request_id) {
    chunks = last_batch_[learner_id];  // a repeated request: send the same batch again
    ++resent_;
    LOG_WARN("replay: learner {} repeated request {}: sending its batch again", learner_id, r.request_id);
    FillChunks(chunks, &chunk_msgs, &batch, /*track_lag=*/false);
  } else {
    current_version_ = r.current_version;  // follows a learner restarted from a checkpoint
    online_.DropStale(current_version_);
    if (!limiter_.CanSample(online_.size_steps())) return false;
    chunks = online_.Sample(r.team_steps, r.min_policy_version);
    if (chunks.empty()) return false;
    FillChunks(chunks, &chunk_msgs, &batch, /*track_lag=*/true);
    limiter_.Sampled();
  }
  RETURN_IF_ERROR(batch_writer_.Write(batch));
  answered_[learner_id] = r.request_id;
  if (r.table == mixture_msg_TABLE_ONLINE) last_batch_[learner_id] = std::move(chunks);
  p->active = false;
  ++batches_;
  return true;
}

void Replay::FillExpertBatch(const mixture_msg_SampleRequest& r,
                             std::vector<mixture_msg_Demonstration>* demo_msgs,
                             mixture_msg_SampleBatch* batch) const {
  const int64_t size = static_cast<int64_t>(expert_.episodes().size());
  const int64_t first = std::clamp<int64_t>(r.first_episode, 0, size);
  demo_msgs->resize(static_cast<size_t>(size - first));
  for (size_t i = 0; i < demo_msgs->size(); ++i) {
    dds::ToMessageWithOrigin(expert_.episodes()[first + i], first + static_cast<int64_t>(i), header_,
                             &(*demo_msgs)[i]);
  }
  batch->demos._buffer = demo_msgs->data();
  batch->demos._length = batch->demos._maximum = static_cast<uint32_t>(demo_msgs->size());
}

// The chunks as the batch's messages (`chunk_msgs` owns them until the batch is written); with
// `track_lag`, the largest policy lag seen is updated.
void Replay::FillChunks(const std::vector<core::TrajectoryChunk>& chunks,
                        std::vector<mixture_msg_Trajectory>* chunk_msgs,
                        mixture_msg_SampleBatch* batch, bool track_lag) {
  chunk_msgs->resize(chunks.size());
  for (size_t i = 0; i < chunks.size(); ++i) {
    dds::ToMessage(chunks[i], 0, static_cast<int64_t>(i), shape_, &(*chunk_msgs)[i]);
    if (track_lag) {
      max_lag_seen_ = std::max(max_lag_seen_, static_cast<double>(current_version_ - chunks[i].policy_version));
    }
  }
  batch->chunks._buffer = chunk_msgs->data();
  batch->chunks._length = batch->chunks._maximum = static_cast<uint32_t>(chunk_msgs->size());
}

void Replay::PublishMetrics() {
  const double dt = std::chrono::duration<double>(Clock::now() - rate_start_).count();
  steps_per_s_ = rate_steps_ / dt;
  mb_per_s_ = rate_bytes_ / dt / 1e6;
  rate_steps_ = rate_bytes_ = 0;
  rate_start_ = Clock::now();
  const OnlineStats& s = online_.stats();
  metrics_.Set("online_steps", online_.size_steps())
      .Set("online_chunks", online_.size_chunks())
      .Set("expert_episodes", static_cast<double>(expert_.episodes().size()))
      .Set("expert_steps", static_cast<double>(expert_.steps()))
      .Set("live_episodes", static_cast<double>(live_episodes_))
      .Set("live_rejected", static_cast<double>(live_rejected_))
      .Set("live_duplicates", static_cast<double>(live_duplicates_))
      .Set("ingest_steps_per_second", steps_per_s_)
      .Set("ingest_mb_per_second", mb_per_s_)
      .Set("inserted_steps", s.inserted_steps)
      .Set("sampled_steps", s.sampled_steps)
      .Set("evicted_steps", s.evicted_steps)
      .Set("stale_steps", s.stale_steps)
      .Set("stale_chunks", s.stale_chunks)
      .Set("dropped_invalid",
           static_cast<double>(bad_chunks_.total() + bad_demos_.total() + bad_requests_.total()))
      .Set("refused_chunks", static_cast<double>(refused_chunks_))
      .Set("refused_steps", static_cast<double>(refused_steps_))
      .Set("refused_weights", static_cast<double>(weights_pin_.refused()))
      .Set("refused_control", static_cast<double>(control_->refused()))
      .Set("live_actors", static_cast<double>(live_actors_.size()))
      .Set("lost_actors", static_cast<double>(lost_actors_.size()))
      .Set("lost_events", static_cast<double>(lost_events_))
      .Set("batches", static_cast<double>(batches_))
      .Set("resent_batches", static_cast<double>(resent_))
      .Set("max_policy_lag", max_lag_seen_)
      .Set("throttled_steps", static_cast<double>(throttled_steps_))
      .Set("throttled_chunks", static_cast<double>(throttled_chunks_))
      .Set("rate_limited", limiter_.CanInsert() ? 0 : 1)
      .Set("uptime_seconds", std::chrono::duration<double>(Clock::now() - start_).count());
  (void)metrics_writer_.Write(metrics_.Build(batches_));
}

Status Replay::WaitForRequests() {
  bool ready = false;
  return request_reader_.Wait(DDS_MSECS(2), &ready);
}

void Replay::LogStop() const {
  LOG_INFO("replay: stopping ({} team steps in, {} batches out, {} invalid samples dropped)",
           steps_in_, batches_, bad_chunks_.total() + bad_demos_.total());
}

}  // namespace

// Steps: (1) live demonstrations into the expert table, (2) trajectories into the online table
// while the rate limiter allows, (3) the learners' new requests, (4) a batch for each pending
// request that can be answered, (5) Metrics when due, (6) when nothing came in or went out,
// wait up to 2 ms for a request.
Status RunReplay(const ReplayOptions& o) {
  dds::InstallStopSignals();
  Replay replay(o);
  RETURN_IF_ERROR(replay.Setup());
  while (!replay.Stopped()) {
    RETURN_IF_ERROR(replay.TakeDemonstrations());
    ASSIGN_OR_RETURN(const bool ingested, replay.TakeTrajectories());
    RETURN_IF_ERROR(replay.TakeRequests());
    ASSIGN_OR_RETURN(const bool answered, replay.AnswerRequests());
    if (replay.MetricsDue()) replay.PublishMetrics();
    if (!ingested && !answered) RETURN_IF_ERROR(replay.WaitForRequests());
  }
  replay.LogStop();
  return replay.ControlError();
}

}  // namespace mixture::replay
