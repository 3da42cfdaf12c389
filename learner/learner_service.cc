#include "learner/metrics_csv.h"
#include "learner/learner_service.h"

#include "learner/checkpoint.h"
#include "learner/run_start.h"

#include <chrono>
#include <memory>
#include <optional>
#include <set>
#include <sstream>
#include <vector>

#include "checkpoint.pb.h"
#include "common/clock.h"
#include "common/file_util.h"
#include "common/logging.h"
#include "common/dds/messages.h"
#include "common/text_proto.h"
#include "learner/learner.h"
#include "learner/threads.h"

namespace mixture::learner {
namespace {

using Clock = std::chrono::steady_clock;

class Service {
 public:
  explicit Service(const LearnerServiceOptions& o) : o_(o) {}
  Status Go();

 private:
  // What one iteration did: ran, got an empty batch (ask again), or saw STOP while waiting.
  enum class Outcome { kRan, kNoData, kStopped };

  Status Setup();
  // One iteration from t0 (live demonstrations first): *m (its seconds included) and *lag, the
  // largest policy lag of its chunks, when it ran.
  StatusOr<Outcome> Iterate(IterationMetrics* m, double* lag);
  // The replay's next rollout_steps online team steps; invalid chunks are dropped and counted.
  Status RequestChunks(std::vector<core::TrajectoryChunk>* chunks);
  // After an iteration: a checkpoint when due, metrics.csv, the new weights and Metrics.
  Status Publish(const IterationMetrics& m, double lag, int64_t* since_checkpoint);
  // The final checkpoint and Metrics, then Metrics every 200 ms until STOP.
  Status Finish();
  Status Checkpoint();
  Status PublishWeights();
  // Sends a request and waits for its batch (repeating the request every request_timeout).
  Status Request(mixture_msg_Table table, int64_t team_steps,
                 const std::function<void(const mixture_msg_SampleBatch&)>& on_batch,
                 int64_t first_episode = 0);
  // Asks the replay for its expert episodes from expert_cursor_ on; the valid ones that are
  // new go into `*added` (the caller adds them to demos_ and the learner).
  Status FetchDemos(std::vector<proto::DemoEpisode>* added);
  // Adds the live episodes that reached the replay since the last call (from the next
  // iteration on); cheap when there are none.
  Status AddLiveDemos();
  // Writes demos_ to RUN_DIR/expert.demo (atomically) when it holds live episodes the file
  // does not have yet.
  Status PersistDemos();
  // Metrics of the last iteration that ran (kept while no new one runs, -1 before the first).
  void PublishMetrics();
  // Whether a batch comes from the replay's writer: the first writer that answered is pinned;
  // another writer's batches are refused (counted) while the pinned one is matched, and the
  // next one to answer is pinned once it is gone (a restarted replay).
  bool FromPinnedReplay(const dds::SampleInfo& info);

  LearnerServiceOptions o_;
  core::TrainerConfig c_;
  std::shared_ptr<const core::EnvSpec> spec_;
  envs::Demonstrations demos_;
  std::unique_ptr<Learner> learner_;
  std::unique_ptr<dds::Participant> participant_;
  dds::Writer<mixture_msg_SampleRequest> request_writer_;
  dds::Writer<mixture_msg_PolicyWeights> weights_writer_;
  dds::Writer<mixture_msg_Metrics> metrics_writer_;
  dds::Reader<mixture_msg_SampleBatch> batch_reader_;
  std::unique_ptr<dds::ControlWatcher> control_;
  std::unique_ptr<dds::MetricsMessage> metrics_;
  dds::ChunkShape shape_;
  dds::DropCounter bad_chunks_{"SampleBatch chunk"};
  dds::DropCounter bad_demos_{"SampleBatch demonstration"};
  std::optional<uint64_t> replay_writer_;  // the pinned SampleBatch writer
  int64_t refused_batches_ = 0;
  // Request ids increase across restarts of the learner (the replay ignores older ids).
  int64_t request_id_ = dds::NowNs() / 1000;
  int64_t env_steps_ = 0;
  // The expert set: the replay's expert table is append-only, so the next episode to ask for
  // is the replay's index after the last one received (rejected ones included).
  int64_t expert_cursor_ = 0;
  int64_t live_episodes_ = 0, live_rejected_ = 0;  // since this process started
  std::set<std::string> origins_;                   // of the live episodes in demos_
  size_t persisted_episodes_ = 0;                   // episodes in RUN_DIR/expert.demo
  double wall_before_ = 0;
  // The last iteration that ran and its largest policy lag (none yet: published as -1).
  std::optional<IterationMetrics> last_;
  double last_lag_ = -1;
  std::vector<std::string> csv_rows_;  // metrics.csv (rollout_seconds = waiting for the batch)
  Clock::time_point start_ = Clock::now();
  dds::Every metrics_due_{1.0};
};

Status Service::Setup() {
  ASSIGN_OR_RETURN(RunStart start, OpenRunDirectory(o_.dir, o_.resume, o_.config, o_.update_threads));
  c_ = start.config;
  const proto::CheckpointManifest& manifest = start.manifest;
  model::SetComputeThreads(o_.threads, o_.blas_threads > 0 ? o_.blas_threads : DefaultBlasThreads(c_));
  ASSIGN_OR_RETURN(spec_, core::MakeEnvSpec(c_.preset));

  ASSIGN_OR_RETURN(participant_, dds::Participant::Create(o_.run.domain, dds::RunPartition(o_.run.run_id)));
  ASSIGN_OR_RETURN(request_writer_, dds::Writer<mixture_msg_SampleRequest>::Create(*participant_));
  ASSIGN_OR_RETURN(weights_writer_, dds::Writer<mixture_msg_PolicyWeights>::Create(*participant_));
  ASSIGN_OR_RETURN(metrics_writer_, dds::CreateMetricsWriter(*participant_));
  ASSIGN_OR_RETURN(batch_reader_, dds::Reader<mixture_msg_SampleBatch>::Create(*participant_));
  ASSIGN_OR_RETURN(control_, dds::ControlWatcher::Create(*participant_));
  metrics_ = std::make_unique<dds::MetricsMessage>("learner", std::to_string(o_.learner_id));

  if (core::NeedsDemos(c_)) {
    demos_.header = envs::MakeDemoHeader(*spec_, proto::DEMO_SOURCE_UNKNOWN, "replay", c_.seed,
                                         c_.model.comm_size);
    std::vector<proto::DemoEpisode> fetched;
    RETURN_IF_ERROR(FetchDemos(&fetched));
    for (auto& e : fetched) {
      demos_.header.set_num_steps(demos_.header.num_steps() + e.length());
      demos_.episodes.push_back(std::move(e));
    }
    demos_.header.set_num_episodes(static_cast<int64_t>(demos_.episodes.size()));
    if (demos_.episodes.empty()) {
      return FailedPreconditionError("the replay's expert table is empty: start `mixture replay` "
                                     "with --demos FILE");
    }
    LOG_INFO("learner: {} demonstration episodes ({} steps) from the replay",
             demos_.episodes.size(), demos_.header.num_steps());
  }
  ASSIGN_OR_RETURN(learner_, Learner::Create(c_, spec_, core::NeedsDemos(c_) ? &demos_ : nullptr));
  if (core::NeedsDemos(c_)) RETURN_IF_ERROR(PersistDemos());
  if (o_.resume) {
    RETURN_IF_ERROR(LoadCheckpoint(*learner_, manifest, o_.dir));
    env_steps_ = manifest.env_steps();
    wall_before_ = manifest.wall_seconds();
    LOG_INFO("learner: resumed at iteration {} (policy version {})", learner_->iteration(),
             learner_->version());
    ASSIGN_OR_RETURN(csv_rows_, learner::MetricsCsvRowsUpTo(o_.dir + "/metrics.csv", learner_->iteration()));
  }
  const core::FlatWeights w = learner_->PolicyWeights();
  shape_ = dds::MakeChunkShape(*spec_, c_.model.comm_size, c_.model.hidden, w.layout_hash);
  return Status::Ok();
}

Status Service::FetchDemos(std::vector<proto::DemoEpisode>* added) {
  const int64_t first = expert_cursor_;
  int64_t received = 0;
  RETURN_IF_ERROR(Request(mixture_msg_TABLE_EXPERT, 0, [&](const mixture_msg_SampleBatch& b) {
    received = b.demos._length;
    for (uint32_t i = 0; i < b.demos._length; ++i) {
      auto e = dds::FromMessage(b.demos._buffer[i], demos_.header);
      if (!e.ok()) {
        ++live_rejected_;
        bad_demos_.Drop("replay", e.status());
        continue;
      }
      if (!e->origin().empty() && !origins_.insert(e->origin()).second) {
        ++live_rejected_;
        bad_demos_.Drop("replay", InvalidArgumentError("episode " + e->origin() + " is already held"));
        continue;
      }
      added->push_back(std::move(*e));
    }
  }, first));
  expert_cursor_ = first + received;
  return Status::Ok();
}

Status Service::AddLiveDemos() {
  std::vector<proto::DemoEpisode> added;
  RETURN_IF_ERROR(FetchDemos(&added));
  if (added.empty()) return Status::Ok();
  Status st = learner_->AddDemonstrations(added);
  if (!st.ok()) {  // validated against the same spec: not expected; never trusted
    live_rejected_ += static_cast<int64_t>(added.size());
    for (const auto& e : added) origins_.erase(e.origin());
    bad_demos_.Drop("replay", st);
    return Status::Ok();
  }
  int64_t steps = 0;
  for (auto& e : added) {
    steps += e.length();
    demos_.episodes.push_back(std::move(e));
  }
  demos_.header.set_num_episodes(static_cast<int64_t>(demos_.episodes.size()));
  demos_.header.set_num_steps(demos_.header.num_steps() + steps);
  live_episodes_ += static_cast<int64_t>(added.size());
  LOG_INFO("learner: {} live demonstration episodes ({} steps) added: the expert set holds {} episodes, {} steps",
           added.size(), steps, learner_->demo_episodes(), learner_->demo_steps());
  return PersistDemos();
}

Status Service::PersistDemos() {
  if (demos_.episodes.size() == persisted_episodes_ || origins_.empty()) return Status::Ok();
  Status st = envs::WriteDemoFile(o_.dir + "/expert.demo", demos_.header, demos_.episodes);
  if (!st.ok()) return Status(st.code(), o_.dir + "/expert.demo: " + st.message());
  persisted_episodes_ = demos_.episodes.size();
  return Status::Ok();
}

Status Service::Request(mixture_msg_Table table, int64_t team_steps,
                        const std::function<void(const mixture_msg_SampleBatch&)>& on_batch,
                        int64_t first_episode) {
  mixture_msg_SampleRequest r{};
  r.learner_id = o_.learner_id;
  r.request_id = ++request_id_;
  r.table = table;
  r.team_steps = team_steps;
  r.first_episode = first_episode;
  r.current_version = learner_ ? learner_->version() : 0;
  r.min_policy_version = std::max<int64_t>(0, r.current_version - o_.max_policy_lag);
  Clock::time_point sent = Clock::now() - std::chrono::hours(1);
  bool done = false, replay_was_gone = false;
  while (!done) {
    if (control_->Stopped()) return Status(StatusCode::kUnavailable, "stop requested");
    // Sent only to a matched replay (the topic is volatile: a request written before the
    // replay's reader matched is lost, and was repeated only after request_timeout, 5 s of
    // every run's start); sent at once when a replay (again) matches. The request's readers
    // are the replay and the actors (which renew their share on a repeated request), so the
    // replay is told by the batch topic's writers; a request with no reader at all would be lost.
    ASSIGN_OR_RETURN(const int request_readers, request_writer_.MatchedReaders());
    ASSIGN_OR_RETURN(const int replays, batch_reader_.MatchedWriters());
    if (request_readers == 0 || replays == 0) {
      replay_was_gone = true;
    } else if (replay_was_gone || SecondsSince(sent) > o_.request_timeout) {
      if (SecondsSince(sent) < 3600 && !replay_was_gone) {
        LOG_INFO("learner: still waiting for {} team steps from the replay (request {})",
                 team_steps, r.request_id);
      }
      RETURN_IF_ERROR(request_writer_.Write(r));
      sent = Clock::now();
      replay_was_gone = false;
    }
    if (learner_ && metrics_due_.Due()) PublishMetrics();  // about once a second while waiting
    bool ready = false;
    RETURN_IF_ERROR(batch_reader_.Wait(DDS_MSECS(100), &ready));
    RETURN_IF_ERROR(batch_reader_
                        .Take(8, [&](const mixture_msg_SampleBatch& b, const dds::SampleInfo& info) {
                          if (!info.valid_data || b.learner_id != o_.learner_id ||
                              b.request_id != r.request_id || done || !FromPinnedReplay(info)) {
                            return;
                          }
                          on_batch(b);
                          done = true;
                        })
                        .status());
  }
  return Status::Ok();
}

bool Service::FromPinnedReplay(const dds::SampleInfo& info) {
  if (replay_writer_ && *replay_writer_ != info.publication_handle &&
      batch_reader_.IsMatchedWriter(*replay_writer_)) {
    if (refused_batches_++ == 0) {
      LOG_WARN("learner: refused a SampleBatch of another writer than the replay's (counted as refused_batches)");
    }
    return false;
  }
  replay_writer_ = info.publication_handle;
  return true;
}

Status Service::PublishWeights() {
  const core::FlatWeights w = learner_->PolicyWeights();
  mixture_msg_PolicyWeights msg;
  dds::ToMessage(w, learner_->version(), learner_->iteration(), env_steps_, c_.preset, &msg);
  return weights_writer_.Write(msg);
}

Status Service::Checkpoint() {
  proto::CheckpointManifest m;
  ToProto(c_, m.mutable_config());
  m.set_iteration(learner_->iteration());
  m.set_policy_version(learner_->version());
  m.set_env_steps(env_steps_);
  m.set_wall_seconds(wall_before_ + SecondsSince(start_));
  m.set_layout_hash(shape_.layout_hash);
  return SaveCheckpoint(*learner_, std::move(m), o_.dir);
}

void Service::PublishMetrics() {
  const IterationMetrics m = last_.value_or(IterationMetrics{});
  auto last = [&](double v) { return last_ ? v : -1.0; };
  const double lag = last_lag_;
  metrics_->Set("iteration", static_cast<double>(learner_->iteration()))
      .Set("iterations", c_.iterations)
      .Set("policy_version", static_cast<double>(learner_->version()))
      .Set("env_steps", static_cast<double>(env_steps_))
      .Set("iteration_seconds", last(m.seconds))
      .Set("wait_seconds", last(m.rollout_seconds))
      .Set("steps_per_second", last(m.seconds > 0 ? m.env_steps / m.seconds : 0))
      .Set("policy_loss", last(m.policy_loss))
      .Set("value_loss", last(m.value_loss))
      .Set("bc_loss", last(m.bc_loss))
      .Set("mim_loss", last(m.mim_loss))
      .Set("discriminator_loss", last(m.discriminator_loss))
      .Set("rollout_length", last(m.rollout_length))
      .Set("policy_lag", lag)
      .Set("dropped_invalid", static_cast<double>(bad_chunks_.total()))
      .Set("refused_control", static_cast<double>(control_->refused()))
      .Set("refused_batches", static_cast<double>(refused_batches_))
      .Set("expert_episodes", static_cast<double>(learner_->demo_episodes()))
      .Set("expert_steps", static_cast<double>(learner_->demo_steps()))
      .Set("live_episodes", static_cast<double>(live_episodes_))
      .Set("live_rejected", static_cast<double>(live_rejected_))
      .Set("wall_seconds", wall_before_ + SecondsSince(start_))
      .Set("done", learner_->iteration() >= c_.iterations ? 1 : 0);
  (void)metrics_writer_.Write(metrics_->Build(learner_->iteration()));
}

StatusOr<Service::Outcome> Service::Iterate(IterationMetrics* m, double* lag) {
  const auto t0 = Clock::now();
  if (core::NeedsDemos(c_)) {  // live demonstrations, from this iteration on
    Status st = AddLiveDemos();
    if (st.code() == StatusCode::kUnavailable) return Outcome::kStopped;  // stop requested while waiting
    RETURN_IF_ERROR(st);
  }
  if (c_.method == core::Method::kBcDc) {
    *m = learner_->RunBcEpoch();
  } else {
    std::vector<core::TrajectoryChunk> chunks;
    Status st = RequestChunks(&chunks);
    if (st.code() == StatusCode::kUnavailable) return Outcome::kStopped;  // stop requested while waiting
    RETURN_IF_ERROR(st);
    if (chunks.empty()) return Outcome::kNoData;
    const double wait = SecondsSince(t0);
    for (const auto& ch : chunks) *lag = std::max(*lag, static_cast<double>(learner_->version() - ch.policy_version));
    *m = learner_->RunIteration(chunks);
    m->rollout_seconds = wait;
  }
  m->seconds = SecondsSince(t0);
  env_steps_ += m->env_steps;
  return Outcome::kRan;
}

Status Service::RequestChunks(std::vector<core::TrajectoryChunk>* chunks) {
  return Request(mixture_msg_TABLE_ONLINE, c_.rollout_steps, [&](const mixture_msg_SampleBatch& b) {
    for (uint32_t i = 0; i < b.chunks._length; ++i) {
      Status v = dds::ValidateTrajectory(b.chunks._buffer[i], shape_);
      if (!v.ok()) { bad_chunks_.Drop("replay", v); continue; }
      chunks->push_back(dds::FromMessage(b.chunks._buffer[i]));
    }
  });
}

Status Service::Publish(const IterationMetrics& m, double lag, int64_t* since_checkpoint) {
  // Checkpoint before publishing: no version is ever seen outside that a restarted learner
  // (checkpoint_every = 1) would not continue from.
  if (++*since_checkpoint >= o_.checkpoint_every || control_->checkpoint_requested()) {
    RETURN_IF_ERROR(Checkpoint());
    *since_checkpoint = 0;
  }
  csv_rows_.push_back(learner::MetricsCsvRow(learner_->iteration(), env_steps_, wall_before_ + SecondsSince(start_),
                                    m, false, 0, 0));
  RETURN_IF_ERROR(WriteFileAtomically(o_.dir + "/metrics.csv", MetricsCsvText(csv_rows_)));
  RETURN_IF_ERROR(PublishWeights());
  last_ = m;
  last_lag_ = lag;
  PublishMetrics();
  LOG_INFO("learner: iteration {}/{} | {} env steps | {:.2f} s (waited {:.2f} s) | lag {} | pol {:+.4f} bc {:.3f}",
           learner_->iteration(), c_.iterations, env_steps_, m.seconds, m.rollout_seconds, lag,
           m.policy_loss, m.bc_loss);
  return Status::Ok();
}

Status Service::Finish() {
  RETURN_IF_ERROR(Checkpoint());
  PublishMetrics();
  LOG_INFO("learner: {} at iteration {} (checkpoint written)",
           learner_->iteration() >= c_.iterations ? "done" : "stopped", learner_->iteration());
  // Stay until the weights reached the readers (they are transient-local, but this process
  // owns them); the orchestrator stops us with Control STOP.
  while (!control_->Stopped()) {
    PublishMetrics();
    dds_sleepfor(DDS_MSECS(200));
  }
  return control_->error();  // the Control topic failed: the exit status says so
}

// Steps: (1) set up and publish the first weights, (2) per iteration: the live demonstrations,
// then a batch from the replay (or a BC epoch) through the learner, (3) a checkpoint when due,
// metrics.csv, the new weights and Metrics, (4) after the last iteration or STOP: the final
// checkpoint, then Metrics until STOP.
Status Service::Go() {
  RETURN_IF_ERROR(Setup());
  RETURN_IF_ERROR(PublishWeights());
  PublishMetrics();
  int64_t since_checkpoint = 0;
  while (learner_->iteration() < c_.iterations) {
    if (control_->Stopped()) break;
    IterationMetrics m;
    double lag = 0;
    ASSIGN_OR_RETURN(const Outcome outcome, Iterate(&m, &lag));
    if (outcome == Outcome::kStopped) break;
    if (outcome == Outcome::kNoData) continue;
    RETURN_IF_ERROR(Publish(m, lag, &since_checkpoint));
  }
  return Finish();
}

}  // namespace

Status RunLearnerService(const LearnerServiceOptions& options) {
  dds::InstallStopSignals();
  Service s(options);
  return s.Go();
}

}  // namespace mixture::learner
