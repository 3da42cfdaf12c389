#include "actor/actor.h"

#include <chrono>
#include <memory>
#include <vector>

#include "common/logging.h"
#include "common/messages.h"
#include "common/rng.h"
#include "learner/policy_layout.h"
#include "learner/rollout_worker.h"
#include "learner/threads.h"

namespace mixture::actor {
namespace {

using Clock = std::chrono::steady_clock;

double Since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

}  // namespace

Status RunActor(const ActorOptions& o) {
  dds::InstallStopSignals();
  learner::SetComputeThreads(1, 1);
  const learner::TrainerConfig& c = o.config;
  ASSIGN_OR_RETURN(std::shared_ptr<const envs::EnvSpec> spec, envs::MakeEnvSpec(c.preset));
  const learner::PolicyLayoutInfo layout = learner::PolicyLayout(*spec, c.model);
  const dds::ChunkShape shape =
      dds::MakeChunkShape(*spec, c.model.comm_size, c.model.hidden, layout.layout_hash);

  ASSIGN_OR_RETURN(auto participant, dds::Participant::Create(o.run.domain, dds::RunPartition(o.run.run_id)));
  ASSIGN_OR_RETURN(auto weights_reader, dds::Reader<mixture_msg_PolicyWeights>::Create(*participant));
  ASSIGN_OR_RETURN(auto traj_writer, dds::Writer<mixture_msg_Trajectory>::Create(*participant));
  ASSIGN_OR_RETURN(auto metrics_writer, dds::Writer<mixture_msg_Metrics>::Create(*participant));
  ASSIGN_OR_RETURN(auto control, dds::ControlWatcher::Create(*participant));

  learner::RolloutWorker worker(spec, c.model, o.num_envs, c.segment_length,
                                Rng::DeriveSeed(c.seed, 1000 + o.actor_id));
  dds::DropCounter bad_weights("PolicyWeights");
  dds::MetricsMessage metrics("actor", std::to_string(o.actor_id));
  int64_t version = -1;
  const auto start = Clock::now();

  // Installs the newest valid weights among those waiting; true when the version changed.
  auto take_weights = [&]() -> StatusOr<bool> {
    bool changed = false;
    learner::FlatWeights w;
    int64_t newest = version;
    bool fresh = false;
    RETURN_IF_ERROR(weights_reader
                        .Take(8, [&](const mixture_msg_PolicyWeights& m, const dds::SampleInfo& info) {
                          if (!info.valid_data) return;
                          Status st = dds::ValidateWeights(m, layout.layout_hash, layout.num_values);
                          if (!st.ok()) return bad_weights.Drop("learner", st);
                          // The newest sample wins; a lower version than ours means the
                          // learner was restarted from its checkpoint: follow it.
                          newest = m.version;
                          fresh = true;
                          w.layout_hash = m.layout_hash;
                          w.values = dds::CopyOut<float>(m.values);
                        })
                        .status());
    if (fresh && newest != version) {
      RETURN_IF_ERROR(worker.SetWeights(w, newest));
      if (version < 0) {
        LOG_INFO("actor {}: first weights (version {}) after {:.2f} s", o.actor_id, newest, Since(start));
      }
      version = newest;
      changed = true;
    }
    return changed;
  };

  const int64_t budget = o.steps_per_version > 0 ? o.steps_per_version : c.rollout_steps;
  int64_t seq = 0, steps = 0, chunks = 0, steps_this_version = 0, paced_version = -1;
  double paced = 0;
  double blocked = 0;
  Clock::time_point wait_log = Clock::now();
  dds::Every metrics_due(o.metrics_period);
  auto publish_metrics = [&]() {
    const double wall = Since(start);
    metrics.Set("policy_version", static_cast<double>(version))
        .Set("env_steps", static_cast<double>(steps))
        .Set("chunks", static_cast<double>(chunks))
        .Set("steps_per_second", wall > 0 ? steps / wall : 0)
        .Set("blocked_seconds", blocked)
        .Set("paced_seconds", paced)
        .Set("dropped_weights", static_cast<double>(bad_weights.total()))
        .Set("envs", o.num_envs);
    (void)metrics_writer.Write(metrics.Build(chunks));
  };

  while (!control->Stopped()) {
    ASSIGN_OR_RETURN(bool changed, take_weights());
    (void)changed;
    if (version != paced_version) {
      paced_version = version;
      steps_this_version = 0;
    }
    if (version >= 0 && steps_this_version >= budget) {
      // This version's share is published: wait for the learner's next weights.
      const auto t0 = Clock::now();
      bool ready = false;
      RETURN_IF_ERROR(weights_reader.Wait(DDS_MSECS(100), &ready));
      paced += Since(t0);
      if (metrics_due.Due()) publish_metrics();
      continue;
    }
    if (version < 0) {
      bool ready = false;
      RETURN_IF_ERROR(weights_reader.Wait(DDS_MSECS(200), &ready));
      if (Since(wait_log) > 5) {
        LOG_INFO("actor {}: waiting for the learner's weights on run {}", o.actor_id, o.run.run_id);
        wait_log = Clock::now();
      }
      if (metrics_due.Due()) publish_metrics();
      continue;
    }
    std::vector<learner::TrajectoryChunk> batch = worker.Collect(o.collect_steps);
    for (const auto& chunk : batch) {
      mixture_msg_Trajectory msg;
      dds::ToMessage(chunk, o.actor_id, seq++, shape, &msg);
      const auto t0 = Clock::now();
      // The replay's reader may be full (backpressure): keep trying unless stopped.
      const Status st = traj_writer.WriteRetrying(msg, [&] { return control->Stopped(); });
      if (!st.ok() && st.code() != StatusCode::kDeadlineExceeded) return st;
      blocked += Since(t0);
      steps += chunk.length;
      steps_this_version += chunk.length;
      ++chunks;
      if (metrics_due.Due()) publish_metrics();
    }
    if (o.max_chunks > 0 && chunks >= o.max_chunks) break;
  }
  publish_metrics();
  LOG_INFO("actor {}: stopping after {} chunks, {} team steps", o.actor_id, chunks, steps);
  return Status::Ok();
}

}  // namespace mixture::actor
