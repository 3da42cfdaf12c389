// `mixture watch`: the page in viewing mode (ui/watch_session.h) — a checkpoint's policy
// playing episodes, a running training's newest policy (--run-id, over DDS), or a
// demonstration file replayed — served over HTTP.
#include <chrono>
#include <cstdio>
#include <memory>
#include <optional>
#include <string>

#include "common/dds/dds.h"
#include "common/logging.h"
#include "common/dds/messages.h"
#include "common/dds/runtime.h"
#include "core/policy_layout.h"
#include "learner/threads.h"
#include "run/trainer.h"
#include "common/dds/writer_pin.h"
#include "tools/commands.h"
#include "tools/run_flags.h"
#include "ui/http_server.h"
#include "ui/watch_session.h"

namespace mixture::tools {
namespace {

struct WatchFlags {
  std::string checkpoint, demos, run_id, dir, config, secure_dir;
  int domain = -1;
  double wait = 30;
  int episodes = 5;
  uint64_t seed = 0;
  double speed = 1.0;
  bool paused = false;
  std::string bind = "127.0.0.1";
  int port = 8080;
};

// Everything checked before a session or a server starts; errors name the flag.
Status ValidateWatchFlags(const CLI::App& cmd, const WatchFlags& f) {
  const bool checkpoint = !f.checkpoint.empty(), demos = !f.demos.empty(), run = !f.run_id.empty();
  if (checkpoint + demos + run != 1) {
    return InvalidArgumentError("give exactly one of --checkpoint DIR, --demos FILE and --run-id ID");
  }
  if (run) {
    RETURN_IF_ERROR(dds::ValidateRunId(f.run_id));
    if (f.dir.empty() && f.config.empty()) {
      return InvalidArgumentError("--run-id needs --dir RUN_DIR or --config FILE");
    }
    RETURN_IF_ERROR(dds::CheckDomain(f.domain));
    if (!(f.wait > 0)) return InvalidArgumentError("--wait must be > 0");
  } else if (!f.dir.empty() || !f.config.empty() || !f.secure_dir.empty()) {
    return InvalidArgumentError("--dir, --config and --secure apply to --run-id only");
  }
  const bool episodes_set = cmd.get_option("--episodes")->count() > 0;
  if (episodes_set && (f.episodes < 1 || f.episodes > ui::kMaxWatchEpisodes)) {
    return InvalidArgumentError("--episodes must be in [1, " +
                                std::to_string(ui::kMaxWatchEpisodes) + "]");
  }
  if (demos && cmd.get_option("--seed")->count() > 0) {
    return InvalidArgumentError(
        "--seed applies to --checkpoint and --run-id only (demo episodes replay their recorded seeds)");
  }
  if (!(f.speed >= ui::kMinWatchSpeed && f.speed <= ui::kMaxWatchSpeed)) {
    return InvalidArgumentError("--speed must be in [0.1, 50]");
  }
  if (f.bind.empty()) return InvalidArgumentError("--bind must not be empty");
  if (f.port < 0 || f.port > 65535) return InvalidArgumentError("--port must be in [0, 65535]");
  return Status::Ok();
}

// The run's newest PolicyWeights over DDS: Wait blocks for the first, Poll takes what arrived.
class WeightsFollower {
 public:
  static StatusOr<std::unique_ptr<WeightsFollower>> Create(const WatchFlags& f,
                                                           const core::TrainerConfig& config) {
    ASSIGN_OR_RETURN(auto spec, core::MakeEnvSpec(config.preset));
    auto w = std::make_unique<WeightsFollower>();
    w->layout_ = core::PolicyLayout(*spec, config.model);
    ASSIGN_OR_RETURN(w->participant_, dds::Participant::Create(f.domain, dds::RunPartition(f.run_id)));
    ASSIGN_OR_RETURN(w->reader_, dds::Reader<mixture_msg_PolicyWeights>::Create(*w->participant_));
    return w;
  }
  StatusOr<ui::PolicyUpdate> Wait(const std::string& run_id, double seconds) {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    ui::PolicyUpdate u;
    while (!Poll(&u)) {
      if (std::chrono::steady_clock::now() >= deadline) {
        return DeadlineExceededError("no PolicyWeights of run " + run_id + " within " +
                                     std::to_string(static_cast<int>(seconds)) + " s (--wait)");
      }
      bool ready = false;
      RETURN_IF_ERROR(reader_.Wait(100'000'000, &ready));
    }
    return u;
  }
  // The newest valid sample since the last call (invalid ones are logged and dropped), taken
  // from one writer only, as the actor, eval and replay take theirs (dds::WriterPin: the first
  // writer is pinned; others are held, refused while it lives, followed once it is gone; a
  // version more than kMaxWeightsVersionJump above the last is refused).
  bool Poll(ui::PolicyUpdate* u) {
    auto taken = reader_.Take(8, [&](const mixture_msg_PolicyWeights& m, const dds::SampleInfo& info) {
      if (!info.valid_data) return;
      const Status st = dds::ValidateWeights(m, layout_.layout_hash, layout_.num_values);
      if (!st.ok()) return LOG_WARN("watch: PolicyWeights dropped: {}", st.message());
      pin_.Offer(info, m.version, [&] {
        ui::PolicyUpdate p;
        p.version = m.version;
        p.iteration = m.iteration;
        p.weights.layout_hash = m.layout_hash;
        p.weights.values = dds::CopyOut<float>(m.values);
        return p;
      });
    });
    if (!taken.ok()) LOG_WARN("watch: {}", taken.status().message());
    if (pin_.first_refusal()) {
      LOG_WARN("watch: PolicyWeights of a writer other than the run's learner refused (docs/security.md)");
    }
    std::optional<ui::PolicyUpdate> newest = pin_.Resolve(reader_);
    if (!newest) return false;
    *u = std::move(*newest);
    return true;
  }

 private:
  core::PolicyLayoutInfo layout_;
  std::unique_ptr<dds::Participant> participant_;
  dds::Reader<mixture_msg_PolicyWeights> reader_;
  dds::WriterPin<ui::PolicyUpdate> pin_{dds::kMaxWeightsVersionJump};
};

StatusOr<std::unique_ptr<ui::WatchSession>> FollowRun(const CLI::App& cmd, const WatchFlags& f,
                                                      ui::WatchOptions o,
                                                      std::shared_ptr<WeightsFollower>* follower) {
  const std::string path = f.config.empty() ? f.dir + "/config.pbtxt" : f.config;
  auto config = run::LoadRunConfig(path);
  if (!config.ok()) return Status(config.status().code(), path + ": " + config.status().message());
  RETURN_IF_ERROR(JoinSecurely(f.secure_dir, "watch", f.run_id, f.domain));
  ASSIGN_OR_RETURN(auto created, WeightsFollower::Create(f, *config));
  *follower = std::move(created);
  std::printf("watch: waiting for the first PolicyWeights of run %s\n", f.run_id.c_str());
  std::fflush(stdout);
  ASSIGN_OR_RETURN(ui::PolicyUpdate first, (*follower)->Wait(f.run_id, f.wait));
  const int episodes = cmd.get_option("--episodes")->count() > 0 ? f.episodes : 0;
  WeightsFollower* w = follower->get();
  return ui::WatchSession::FromRun(*config, f.run_id, first,
                                   [w](ui::PolicyUpdate* u) { return w->Poll(u); }, episodes,
                                   f.seed, o);
}

Status RunWatch(const CLI::App& cmd, const WatchFlags& f) {
  RETURN_IF_ERROR(ValidateWatchFlags(cmd, f));
  ui::InstallTerminationHandlers();
  model::SetComputeThreads(1);
  ui::WatchOptions o;
  o.playing = !f.paused;
  o.speed = f.speed;
  std::shared_ptr<WeightsFollower> follower;  // outlives the session, which polls it
  std::unique_ptr<ui::WatchSession> session;
  std::string detail;
  if (!f.run_id.empty()) {
    ASSIGN_OR_RETURN(session, FollowRun(cmd, f, o, &follower));
    detail = "(run " + f.run_id + ", its newest policy at every episode)";
  } else if (!f.checkpoint.empty()) {
    ASSIGN_OR_RETURN(session, ui::WatchSession::FromCheckpoint(f.checkpoint, f.episodes, f.seed, o));
    detail = "(" + f.checkpoint + ", " + std::to_string(f.episodes) + " episodes, seed " +
             std::to_string(f.seed) + ")";
  } else {
    const int limit = cmd.get_option("--episodes")->count() > 0 ? f.episodes : 0;
    ASSIGN_OR_RETURN(session, ui::WatchSession::FromDemos(f.demos, limit, o));
    detail = "(" + f.demos + ")";
  }
  ui::ServeOptions serve;
  serve.bind = f.bind;
  serve.port = f.port;
  serve.banner = "watch";
  serve.launch_secret = true;
  serve.detail = detail;
  Status served = ui::ServePage(*session, serve);
  session.reset();  // stops the playback thread before the follower goes
  return served;
}

}  // namespace

void RegisterWatchCommand(CLI::App& app, Status* result) {
  auto f = std::make_shared<WatchFlags>();
  auto* cmd = app.add_subcommand(
      "watch", "serve the page in viewing mode: a checkpoint's policy plays episodes, or a demo "
               "file is replayed");
  cmd->add_option("--checkpoint", f->checkpoint, "checkpoint directory (RUN/best)");
  cmd->add_option("--demos", f->demos, "demonstration file to replay");
  cmd->add_option("--run-id", f->run_id,
                  "follow this running training: its newest PolicyWeights at every episode");
  cmd->add_option("--dir", f->dir, "--run-id: the run directory (its config.pbtxt)");
  cmd->add_option("--config", f->config, "--run-id: the run's config (default DIR/config.pbtxt)");
  cmd->add_option("--domain", f->domain, "--run-id: DDS domain id (-1 = the configured default)")
      ->capture_default_str();
  cmd->add_option("--wait", f->wait, "--run-id: seconds to wait for the first PolicyWeights")
      ->capture_default_str();
  AddSecureFlag(cmd, &f->secure_dir, "watch", "with --run-id only");
  cmd->add_option("--episodes", f->episodes,
                  "episodes to play (--demos: the file's first N, default all; --run-id: default "
                  "unlimited)")
      ->capture_default_str();
  cmd->add_option("--seed", f->seed,
                  "--checkpoint: episode k plays env seed DeriveSeed(DeriveSeed(seed, 0), k)")
      ->capture_default_str();
  cmd->add_option("--speed", f->speed, "initial speed: steps per 0.5 s, in [0.1, 50]")
      ->capture_default_str();
  cmd->add_flag("--paused", f->paused, "start paused (press play or step on the page)");
  cmd->add_option("--bind", f->bind, "address to listen on")->capture_default_str();
  cmd->add_option("--port", f->port, "port (0 = any free port)")->capture_default_str();
  cmd->callback([cmd, f, result] { *result = RunWatch(*cmd, *f); });
}

}  // namespace mixture::tools
