// `mixture record`: the demonstration page (ui/record_session.h) served over HTTP; with --run-id
// every finished round also goes live onto the run's Demonstration topic.
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

#include "common/dds/dds.h"
#include "common/file_util.h"
#include "common/logging.h"
#include "common/dds/messages.h"
#include "common/dds/runtime.h"
#include "envs/demos/demo_io.h"
#include "tools/commands.h"
#include "tools/run_flags.h"
#include "ui/http_server.h"
#include "ui/record_session.h"

namespace mixture::tools {
namespace {

struct RecordFlags {
  EnvFlags env;
  bool with_comm = false;
  bool reveal = false;
  int episodes = 10;
  uint64_t seed = 0;
  double tick_seconds = 0;
  std::string out;
  std::string bind = "127.0.0.1";
  int port = 8080;
  std::string run_id;
  int domain = -1;
  int source_id = -1;
  std::string secure_dir;
};

// A live publisher of finished rounds (one DDS participant in the run's partition).
class LivePublisher {
 public:
  static StatusOr<std::unique_ptr<LivePublisher>> Create(const RecordFlags& f,
                                                         const proto::DemoHeader& header) {
    RETURN_IF_ERROR(dds::ValidateRunId(f.run_id));
    RETURN_IF_ERROR(dds::CheckDomain(f.domain));
    RETURN_IF_ERROR(JoinSecurely(f.secure_dir, "demos", f.run_id, f.domain));
    auto p = std::make_unique<LivePublisher>();
    p->header_ = header;
    // A source id stable across restarts of the same recording (the replay drops repeats).
    const std::string abs = std::filesystem::absolute(f.out).string();
    p->source_id_ = f.source_id >= 0 ? f.source_id
                                     : static_cast<int32_t>(Crc32(abs.data(), abs.size()) & 0x7fffffff);
    ASSIGN_OR_RETURN(p->participant_, dds::Participant::Create(f.domain, dds::RunPartition(f.run_id)));
    ASSIGN_OR_RETURN(p->writer_, dds::Writer<mixture_msg_Demonstration>::Create(*p->participant_));
    return p;
  }
  // Publishes episode `index` of the file (logged, never fatal: the file holds it anyway).
  void Publish(const proto::DemoEpisode& episode, int64_t index) {
    mixture_msg_Demonstration m;
    dds::ToMessage(episode, source_id_, index, header_, &m);
    Status st = writer_.Write(m);
    if (st.ok()) {
      LOG_INFO("record: round {} published live (source {})", index, source_id_);
    } else {
      LOG_WARN("record: round {} not published: {}", index, st.message());
    }
  }

 private:
  proto::DemoHeader header_;
  int32_t source_id_ = 0;
  std::unique_ptr<dds::Participant> participant_;
  dds::Writer<mixture_msg_Demonstration> writer_;
};

Status RunRecord(const RecordFlags& f) {
  ui::InstallTerminationHandlers();
  if (f.out.empty()) return InvalidArgumentError("--out is required");
  if (!f.secure_dir.empty() && f.run_id.empty()) {
    return InvalidArgumentError("--secure is for --run-id (live demonstrations to a run)");
  }
  if (f.port < 0 || f.port > 65535) return InvalidArgumentError("--port must be in [0, 65535]");
  ASSIGN_OR_RETURN(auto spec, core::MakeEnvSpec(f.env.preset, {f.env.n_fires, f.env.max_steps}));
  ui::RecordOptions o;
  o.spec = spec;
  o.out = f.out;
  o.with_comm = f.with_comm;
  o.reveal = f.reveal;
  o.tick_seconds = f.tick_seconds;
  o.episodes = f.episodes;
  o.seed = f.seed;
  std::unique_ptr<LivePublisher> live;
  auto published = std::make_shared<int64_t>(0);
  if (!f.run_id.empty()) {
    const proto::DemoHeader header = envs::MakeDemoHeader(
        *spec, proto::DEMO_SOURCE_HUMAN, "record", f.seed, f.with_comm ? core::kCommSize : 0);
    ASSIGN_OR_RETURN(live, LivePublisher::Create(f, header));
  }
  ui::RecordSession* session_ptr = nullptr;
  if (live) {
    o.on_episode = [&live, &session_ptr](const proto::DemoEpisode& e) {
      live->Publish(e, session_ptr->rounds_recorded() - 1);
    };
  }
  ASSIGN_OR_RETURN(auto session, ui::RecordSession::Create(std::move(o)));
  session_ptr = session.get();
  ui::ServeOptions serve;
  serve.bind = f.bind;
  serve.port = f.port;
  serve.banner = "record";
  serve.launch_secret = true;
  serve.detail = "(" + spec->preset + (f.with_comm ? ", with comm" : "") + " -> " + f.out +
                 ", " + std::to_string(session->rounds_recorded()) + " rounds in the file)";
  RETURN_IF_ERROR(ui::ServePage(*session, serve));
  std::printf("record: %lld rounds in %s\n", static_cast<long long>(session->rounds_recorded()),
              f.out.c_str());
  return session->write_status();
}

}  // namespace

void RegisterRecordCommand(CLI::App& app, Status* result) {
  auto f = std::make_shared<RecordFlags>();
  auto* cmd = app.add_subcommand(
      "record", "serve the demonstration page: a person plays the team, rounds go to --out");
  AddEnvFlags(cmd, &f->env);
  cmd->add_flag("--with-comm", f->with_comm,
                "the demonstrator also picks each robot's message (26 symbols; MA-GAIL's data)");
  cmd->add_flag("--reveal", f->reveal, "show every prey / fire, not only what the robots have seen");
  cmd->add_option("--episodes", f->episodes, "rounds to record (0 = until stopped)")
      ->capture_default_str();
  cmd->add_option("--seed", f->seed, "round k plays env seed DeriveSeed(seed, k), as demos generate")
      ->capture_default_str();
  cmd->add_option("--tick-seconds", f->tick_seconds,
                  "advance the world every T seconds (robots without an action stay); 0 = when "
                  "every robot has an action")
      ->capture_default_str();
  cmd->add_option("--out", f->out, "demonstration file (created, or appended to)")->required();
  cmd->add_option("--bind", f->bind, "address to listen on")->capture_default_str();
  cmd->add_option("--port", f->port, "port (0 = any free port)")->capture_default_str();
  cmd->add_option("--run-id", f->run_id, "also publish each finished round to this run (live demos)");
  cmd->add_option("--domain", f->domain, "DDS domain id (-1 = the configured default)")
      ->capture_default_str();
  cmd->add_option("--source-id", f->source_id,
                  "demonstration source id on the run (-1 = derived from --out)")
      ->capture_default_str();
  AddSecureFlag(cmd, &f->secure_dir, "demos", "with --run-id only");
  cmd->callback([f, result] { *result = RunRecord(*f); });
}

}  // namespace mixture::tools
