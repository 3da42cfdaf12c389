// `mixture watch`: the page in viewing mode (ui/watch_session.h) — a checkpoint's policy
// playing episodes, or a demonstration file replayed — served over HTTP.
#include <memory>
#include <string>

#include "learner/threads.h"
#include "tools/commands.h"
#include "ui/http_server.h"
#include "ui/watch_session.h"

namespace mixture::tools {
namespace {

struct WatchFlags {
  std::string checkpoint, demos;
  int episodes = 5;
  uint64_t seed = 0;
  double speed = 1.0;
  bool paused = false;
  std::string bind = "127.0.0.1";
  int port = 8080;
};

// Everything checked before a session or a server starts; errors name the flag.
Status ValidateWatchFlags(const CLI::App& cmd, const WatchFlags& f) {
  const bool checkpoint = !f.checkpoint.empty(), demos = !f.demos.empty();
  if (checkpoint == demos) return InvalidArgumentError("give exactly one of --checkpoint DIR and --demos FILE");
  const bool episodes_set = cmd.get_option("--episodes")->count() > 0;
  if (episodes_set && (f.episodes < 1 || f.episodes > ui::kMaxWatchEpisodes)) {
    return InvalidArgumentError("--episodes must be in [1, " + std::to_string(ui::kMaxWatchEpisodes) + "]");
  }
  if (demos && cmd.get_option("--seed")->count() > 0) {
    return InvalidArgumentError("--seed applies to --checkpoint only (demo episodes replay their recorded seeds)");
  }
  if (!(f.speed >= ui::kMinWatchSpeed && f.speed <= ui::kMaxWatchSpeed)) {
    return InvalidArgumentError("--speed must be in [0.1, 50]");
  }
  if (f.bind.empty()) return InvalidArgumentError("--bind must not be empty");
  if (f.port < 0 || f.port > 65535) return InvalidArgumentError("--port must be in [0, 65535]");
  return Status::Ok();
}

Status RunWatch(const CLI::App& cmd, const WatchFlags& f) {
  RETURN_IF_ERROR(ValidateWatchFlags(cmd, f));
  ui::BlockTerminationSignals();
  learner::SetComputeThreads(1);
  ui::WatchOptions o;
  o.playing = !f.paused;
  o.speed = f.speed;
  std::unique_ptr<ui::WatchSession> session;
  std::string detail;
  if (!f.checkpoint.empty()) {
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
  serve.detail = detail;
  return ui::ServePage(*session, serve);
}

}  // namespace

void RegisterWatchCommand(CLI::App& app, Status* result) {
  auto f = std::make_shared<WatchFlags>();
  auto* cmd = app.add_subcommand(
      "watch", "serve the page in viewing mode: a checkpoint's policy plays episodes, or a demo "
               "file is replayed");
  cmd->add_option("--checkpoint", f->checkpoint, "checkpoint directory (RUN/best)");
  cmd->add_option("--demos", f->demos, "demonstration file to replay");
  cmd->add_option("--episodes", f->episodes,
                  "episodes to play (--demos: the file's first N, default all)")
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
