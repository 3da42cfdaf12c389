#include "replay/service.h"

#include <algorithm>
#include <chrono>
#include <map>
#include <set>
#include <vector>

#include "common/logging.h"
#include "common/messages.h"
#include "envs/demo_io.h"
#include "learner/policy_layout.h"
#include "replay/tables.h"

namespace mixture::replay {
namespace {

using Clock = std::chrono::steady_clock;

struct Pending {
  mixture_msg_SampleRequest request{};
  bool active = false;
};

}  // namespace

Status RunReplay(const ReplayOptions& o) {
  dds::InstallStopSignals();
  const learner::TrainerConfig& c = o.config;
  ASSIGN_OR_RETURN(std::shared_ptr<const envs::EnvSpec> spec, envs::MakeEnvSpec(c.preset));
  const learner::PolicyLayoutInfo layout = learner::PolicyLayout(*spec, c.model);
  const dds::ChunkShape shape =
      dds::MakeChunkShape(*spec, c.model.comm_size, c.model.hidden, layout.layout_hash);

  OnlineTable online(o.capacity_steps > 0 ? o.capacity_steps : 4LL * c.rollout_steps, o.max_policy_lag);
  RateLimiter limiter(c.rollout_steps,
                      o.max_inserts_per_sample > 0 ? o.max_inserts_per_sample : 2LL * c.rollout_steps);
  ExpertTable expert;
  int64_t file_duplicates = 0;
  proto::DemoHeader header = envs::MakeDemoHeader(*spec, proto::DEMO_SOURCE_UNKNOWN, "live", 0,
                                                  c.model.comm_size);
  if (!o.demo_file.empty()) {
    ASSIGN_OR_RETURN(envs::Demonstrations demos, envs::ReadDemoFile(o.demo_file, spec.get()));
    header = demos.header;
    for (auto& e : demos.episodes) {
      if (!expert.Add(std::move(e))) ++file_duplicates;
    }
    if (file_duplicates > 0) LOG_WARN("replay: {} repeated episodes of {} left out", file_duplicates, o.demo_file);
    LOG_INFO("replay: expert table holds {} episodes, {} steps from {}", expert.episodes().size(),
             expert.steps(), o.demo_file);
  }

  ASSIGN_OR_RETURN(auto participant, dds::Participant::Create(o.run.domain, dds::RunPartition(o.run.run_id)));
  ASSIGN_OR_RETURN(auto traj_reader, dds::Reader<mixture_msg_Trajectory>::Create(*participant));
  ASSIGN_OR_RETURN(auto demo_reader, dds::Reader<mixture_msg_Demonstration>::Create(*participant));
  ASSIGN_OR_RETURN(auto request_reader, dds::Reader<mixture_msg_SampleRequest>::Create(*participant));
  ASSIGN_OR_RETURN(auto batch_writer, dds::Writer<mixture_msg_SampleBatch>::Create(*participant));
  ASSIGN_OR_RETURN(auto metrics_writer, dds::Writer<mixture_msg_Metrics>::Create(*participant));
  ASSIGN_OR_RETURN(auto control, dds::ControlWatcher::Create(*participant));

  dds::DropCounter bad_chunks("Trajectory"), bad_demos("Demonstration");
  dds::MetricsMessage metrics("replay", "0");
  std::map<int32_t, Pending> pending;        // per learner
  std::map<int32_t, int64_t> answered;       // last request id answered per learner
  // The last online batch per learner: a learner repeats a request whose batch it did not
  // get (lost or late), and gets the same chunks again instead of fresh ones.
  std::map<int32_t, std::vector<learner::TrajectoryChunk>> last_batch;
  int64_t resent = 0;
  std::set<int32_t> live_actors, lost_actors;
  std::map<int32_t, int64_t> last_seq;
  int64_t throttled_chunks = 0, throttled_steps = 0;
  int64_t live_episodes = 0, live_rejected = 0, live_duplicates = 0;
  int64_t lost_events = 0, batches = 0, bytes_in = 0, steps_in = 0, current_version = 0;
  double max_lag_seen = 0;
  const auto start = Clock::now();
  dds::Every metrics_due(o.metrics_period);
  auto rate_start = Clock::now();
  int64_t rate_steps = 0, rate_bytes = 0;
  double steps_per_s = 0, mb_per_s = 0;

  while (!control->Stopped()) {
    bool idle = true;
    // Live demonstrations.
    RETURN_IF_ERROR(demo_reader
                        .Take(64, [&](const mixture_msg_Demonstration& m, const dds::SampleInfo& info) {
                          if (!info.valid_data) return;
                          const std::string source = "demo source " + std::to_string(m.source_id);
                          if (m.source_id < 0 || m.episode < 0) {
                            ++live_rejected;
                            return bad_demos.Drop(source, InvalidArgumentError("negative source_id or episode"));
                          }
                          auto e = dds::FromMessage(m, header);
                          if (!e.ok()) {
                            ++live_rejected;
                            return bad_demos.Drop(source, e.status());
                          }
                          const std::string origin = e->origin();
                          if (!expert.Add(std::move(*e))) {
                            ++live_duplicates;  // delivered again (a transient-local replay)
                            return;
                          }
                          if (live_episodes++ == 0 || live_episodes % 100 == 0) {
                            LOG_INFO("replay: live demonstration {} added (expert table: {} episodes, {} steps)",
                                     origin, expert.episodes().size(), expert.steps());
                          }
                        })
                        .status());
    // Trajectories, while the rate limiter allows.
    {
      ASSIGN_OR_RETURN(int n, traj_reader.Take(32, [&](const mixture_msg_Trajectory& m,
                                                       const dds::SampleInfo& info) {
        if (!info.valid_data) {
          if (info.writer_gone && live_actors.erase(m.actor_id)) {
            lost_actors.insert(m.actor_id);
            ++lost_events;
            LOG_WARN("replay: lost actor {} (its writer is gone; training continues)", m.actor_id);
          }
          return;
        }
        const std::string source = "actor " + std::to_string(m.actor_id);
        Status st = dds::ValidateTrajectory(m, shape);
        if (!st.ok()) return bad_chunks.Drop(source, st);
        if (live_actors.insert(m.actor_id).second) {
          if (lost_actors.erase(m.actor_id)) LOG_INFO("replay: actor {} is back", m.actor_id);
          else LOG_INFO("replay: actor {} joined", m.actor_id);
        }
        last_seq[m.actor_id] = m.seq;
        if (!limiter.CanInsert() && online.size_steps() >= c.rollout_steps) {
          ++throttled_chunks;  // the learner is not keeping up: bounded, counted
          throttled_steps += m.length;
          return;
        }
        const int64_t bytes = 4LL * (m.obs._length + m.log_probs._length + m.env_rewards._length +
                                     m.segment_hidden._length + m.actions._length +
                                     m.messages._length) + m.terminals._length;
        bytes_in += bytes;
        rate_bytes += bytes;
        steps_in += m.length;
        rate_steps += m.length;
        limiter.Inserted(m.length);
        online.Insert(dds::FromMessage(m));
      }));
      if (n > 0) idle = false;
    }
    // Requests.
    RETURN_IF_ERROR(request_reader
                        .Take(16, [&](const mixture_msg_SampleRequest& r, const dds::SampleInfo& info) {
                          if (!info.valid_data) return;
                          auto it = answered.find(r.learner_id);
                          if (it != answered.end() && r.request_id < it->second) return;
                          pending[r.learner_id].request = r;
                          pending[r.learner_id].active = true;
                        })
                        .status());
    for (auto& [learner_id, p] : pending) {
      if (!p.active) continue;
      const mixture_msg_SampleRequest& r = p.request;
      mixture_msg_SampleBatch batch{};
      batch.learner_id = learner_id;
      batch.request_id = r.request_id;
      batch.table = r.table;
      std::vector<mixture_msg_Demonstration> demo_msgs;
      std::vector<learner::TrajectoryChunk> chunks;
      std::vector<mixture_msg_Trajectory> chunk_msgs;
      if (r.table == mixture_msg_TABLE_EXPERT) {
        // Episodes [first_episode, end) of the append-only table (none: an empty batch).
        const int64_t size = static_cast<int64_t>(expert.episodes().size());
        const int64_t first = std::clamp<int64_t>(r.first_episode, 0, size);
        demo_msgs.resize(static_cast<size_t>(size - first));
        for (size_t i = 0; i < demo_msgs.size(); ++i) {
          dds::ToMessageWithOrigin(expert.episodes()[first + i], first + static_cast<int64_t>(i), header,
                                   &demo_msgs[i]);
        }
        batch.demos._buffer = demo_msgs.data();
        batch.demos._length = batch.demos._maximum = static_cast<uint32_t>(demo_msgs.size());
      } else if (answered.count(learner_id) && answered[learner_id] == r.request_id) {
        chunks = last_batch[learner_id];  // a repeated request: send the same batch again
        ++resent;
        LOG_WARN("replay: learner {} repeated request {}: sending its batch again", learner_id, r.request_id);
        chunk_msgs.resize(chunks.size());
        for (size_t i = 0; i < chunks.size(); ++i) dds::ToMessage(chunks[i], 0, static_cast<int64_t>(i), shape, &chunk_msgs[i]);
        batch.chunks._buffer = chunk_msgs.data();
        batch.chunks._length = batch.chunks._maximum = static_cast<uint32_t>(chunk_msgs.size());
      } else {
        current_version = r.current_version;  // follows a learner restarted from a checkpoint
        online.DropStale(current_version);
        if (!limiter.CanSample(online.size_steps())) continue;
        chunks = online.Sample(r.team_steps, r.min_policy_version);
        if (chunks.empty()) continue;
        chunk_msgs.resize(chunks.size());
        for (size_t i = 0; i < chunks.size(); ++i) {
          dds::ToMessage(chunks[i], 0, static_cast<int64_t>(i), shape, &chunk_msgs[i]);
          max_lag_seen = std::max(max_lag_seen, static_cast<double>(current_version - chunks[i].policy_version));
        }
        batch.chunks._buffer = chunk_msgs.data();
        batch.chunks._length = batch.chunks._maximum = static_cast<uint32_t>(chunk_msgs.size());
        limiter.Sampled();
      }
      RETURN_IF_ERROR(batch_writer.Write(batch));
      answered[learner_id] = r.request_id;
      if (r.table == mixture_msg_TABLE_ONLINE) last_batch[learner_id] = std::move(chunks);
      p.active = false;
      ++batches;
      idle = false;
    }
    if (metrics_due.Due()) {
      const double dt = std::chrono::duration<double>(Clock::now() - rate_start).count();
      steps_per_s = rate_steps / dt;
      mb_per_s = rate_bytes / dt / 1e6;
      rate_steps = rate_bytes = 0;
      rate_start = Clock::now();
      const OnlineStats& s = online.stats();
      metrics.Set("online_steps", online.size_steps())
          .Set("online_chunks", online.size_chunks())
          .Set("expert_episodes", static_cast<double>(expert.episodes().size()))
          .Set("expert_steps", static_cast<double>(expert.steps()))
          .Set("live_episodes", static_cast<double>(live_episodes))
          .Set("live_rejected", static_cast<double>(live_rejected))
          .Set("live_duplicates", static_cast<double>(live_duplicates))
          .Set("ingest_steps_per_second", steps_per_s)
          .Set("ingest_mb_per_second", mb_per_s)
          .Set("inserted_steps", s.inserted_steps)
          .Set("sampled_steps", s.sampled_steps)
          .Set("evicted_steps", s.evicted_steps)
          .Set("stale_steps", s.stale_steps)
          .Set("stale_chunks", s.stale_chunks)
          .Set("dropped_invalid", static_cast<double>(bad_chunks.total() + bad_demos.total()))
          .Set("live_actors", static_cast<double>(live_actors.size()))
          .Set("lost_actors", static_cast<double>(lost_actors.size()))
          .Set("lost_events", static_cast<double>(lost_events))
          .Set("batches", static_cast<double>(batches))
          .Set("resent_batches", static_cast<double>(resent))
          .Set("max_policy_lag", max_lag_seen)
          .Set("throttled_steps", static_cast<double>(throttled_steps))
          .Set("throttled_chunks", static_cast<double>(throttled_chunks))
          .Set("rate_limited", limiter.CanInsert() ? 0 : 1)
          .Set("uptime_seconds", std::chrono::duration<double>(Clock::now() - start).count());
      (void)metrics_writer.Write(metrics.Build(batches));
    }
    if (idle) {
      bool ready = false;
      RETURN_IF_ERROR(request_reader.Wait(DDS_MSECS(2), &ready));
    }
  }
  LOG_INFO("replay: stopping ({} team steps in, {} batches out, {} invalid samples dropped)",
           steps_in, batches, bad_chunks.total() + bad_demos.total());
  return Status::Ok();
}

}  // namespace mixture::replay
