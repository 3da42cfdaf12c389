#include "run/orchestrator.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <memory>
#include <vector>

#include "common/dds/messages.h"
#include "common/dds/profile.h"
#include "common/dds/runtime.h"
#include "common/file_util.h"
#include "common/logging.h"
#include "common/security.h"
#include "envs/demos/demo_io.h"
#include "learner/run_start.h"
#include "run/children.h"
#include "learner/metrics_csv.h"
#include "run/supervisor.h"

namespace mixture::run {
namespace {

using Clock = std::chrono::steady_clock;

std::string MakeRunId(const std::string& dir) {
  std::string base = std::filesystem::path(dir).filename().string();
  if (base.empty()) base = "run";
  std::string clean;
  for (char c : base) {
    clean += (std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_') ? c : '-';
  }
  char suffix[24];
  std::snprintf(suffix, sizeof(suffix), "-%x%04x",
                static_cast<unsigned>(dds::NowNs() / 1000000 & 0xffffff),
                static_cast<unsigned>(getpid() & 0xffff));
  return clean.substr(0, 32) + suffix;
}

std::vector<std::string> SecureRoles(int actors) {
  std::vector<std::string> roles = {"orchestrator", "replay", "learner", "eval"};
  if (actors > 0) roles.push_back("actor");
  return roles;
}

// What the orchestrator decided before starting anything.
struct Plan {
  core::TrainerConfig config;
  std::string dir, run_id, demos;
  std::string base_uri;  // this process's CYCLONEDDS_URI before any role fragment
  int actors = 0, envs = 0;
};

StatusOr<Plan> PrepareRun(const TrainOptions& options, const DistributedOptions& d) {
  Plan p;
  p.dir = options.out_dir;
  const char* base = std::getenv("CYCLONEDDS_URI");
  p.base_uri = base ? base : "";
  p.run_id = d.run_id.empty() ? MakeRunId(p.dir) : d.run_id;
  RETURN_IF_ERROR(dds::ValidateRunId(p.run_id));
  if (!d.secure_dir.empty()) {  // before anything is written
    RETURN_IF_ERROR(security::CheckSecureDir(d.secure_dir, SecureRoles(d.actors)));
    RETURN_IF_ERROR(security::CheckSecureRun(d.secure_dir, p.run_id, d.domain));
  }
  ASSIGN_OR_RETURN(learner::RunStart start,
                   learner::OpenRunDirectory(p.dir, options.resume, options.config));
  p.config = start.config;
  p.actors = p.config.method == core::Method::kBcDc ? 0 : d.actors;
  if (p.actors == 0 && p.config.method != core::Method::kBcDc) {
    return InvalidArgumentError("--actors must be >= 1 for online methods");
  }
  p.envs = d.envs_per_actor > 0 ? d.envs_per_actor : std::max(1, p.config.num_envs / std::max(1, p.actors));
  ASSIGN_OR_RETURN(auto spec, core::MakeEnvSpec(p.config.preset));
  if (!p.config.demo_file.empty()) {  // what the replay will read, checked before anything is written
    const Status st = envs::ReadDemoFile(p.config.demo_file, spec.get()).status();
    if (!st.ok()) return Status(st.code(), "demo_file: " + st.message());
  }
  RETURN_IF_ERROR(MakeDirs(p.dir + "/logs"));
  RETURN_IF_ERROR(WriteRunConfig(p.config, p.dir));
  RETURN_IF_ERROR(RecordCommand(p.dir, options.resume));
  if (core::NeedsDemos(p.config)) {
    ASSIGN_OR_RETURN(p.demos, PrepareDemoFile(p.config, spec, p.dir));
    // The learner's whole expert set, live demonstrations included: a resumed run starts its
    // replay with it, so that every live episode is kept.
    const std::string expert = p.dir + "/expert.demo";
    std::error_code ec;  // a failed check (permissions) counts as absent: the demo file stays
    if (options.resume && std::filesystem::exists(expert, ec)) {
      p.demos = expert;
      if (options.progress) std::fprintf(stderr, "train: the replay starts with %s\n", expert.c_str());
    }
  }
  RETURN_IF_ERROR(WriteFileAtomically(p.dir + "/run_id", p.run_id + "\n"));
  return p;
}

// Replay, learner, actors, eval, each with the run's address and (secured) its identity.
Status StartRoles(const TrainOptions& options, const DistributedOptions& d, const Plan& p,
                  ChildProcesses* children, Supervisor* supervisor) {
  auto env = [&](const std::string& role, const std::string& name) {
    std::map<std::string, std::string> e = supervisor->Expect(name);
    if (!d.secure_dir.empty()) e["CYCLONEDDS_URI"] = security::SecureRoleUri(p.base_uri, d.secure_dir, role);
    return e;
  };
  const std::vector<std::string> address = {"--run-id", p.run_id, "--domain", std::to_string(d.domain)};
  auto args = [&](std::vector<std::string> head, const std::vector<std::string>& tail) {
    head.insert(head.end(), address.begin(), address.end());
    head.insert(head.end(), tail.begin(), tail.end());
    return head;
  };
  const std::string cfg = p.dir + "/config.pbtxt", lag = std::to_string(d.max_policy_lag);
  std::vector<std::string> replay = {"--config", cfg, "--max-policy-lag", lag};
  if (!p.demos.empty()) replay.insert(replay.end(), {"--demos", p.demos});
  RETURN_IF_ERROR(children->Spawn("replay", args({"replay"}, replay), env("replay", "replay")));
  std::vector<std::string> learner = {"--dir", p.dir, "--max-policy-lag", lag,
                                      "--threads", std::to_string(options.threads),
                                      "--blas-threads", std::to_string(options.blas_threads),
                                      "--update-threads", std::to_string(options.update_threads)};
  if (options.resume) learner.push_back("--resume");
  RETURN_IF_ERROR(children->Spawn("learner", args({"learner"}, learner), env("learner", "learner")));
  // Every actor may produce a whole iteration's data per version, so that any single survivor
  // keeps the learner going when the others die; the surplus is used at lag 1 or throttled.
  const std::string per_version = std::to_string(p.config.rollout_steps);
  for (int i = 0; i < p.actors; ++i) {
    const std::string name = "actor-" + std::to_string(i);
    RETURN_IF_ERROR(children->Spawn(
        name,
        args({"actor"}, {"--config", cfg, "--id", std::to_string(i), "--envs", std::to_string(p.envs),
                         "--steps-per-version", per_version}),
        env("actor", name)));
  }
  return children->Spawn("eval", args({"eval"}, {"--dir", p.dir, "--eval-repeats", std::to_string(d.eval_repeats)}),
                         env("eval", "eval"));
}

std::string Score(const std::map<std::string, double>& v, const char* key) {
  const auto it = v.find(key);
  return it != v.end() && it->second >= 0 ? std::to_string(it->second).substr(0, 6) : "-";
}

void PrintProgress(const core::TrainerConfig& config, Metrics& latest, double wall,
                   const std::string& silent, const std::string& restarts) {
  auto& lm = latest["learner/0"];
  const auto& em = latest["eval/0"];
  std::fprintf(stderr,
               "it %4.0f/%d | steps %9.0f | %7.0f steps/s | %.2f s/it | lag %.0f | eval %s (best %s) | %.0f s%s%s\n",
               lm["iteration"], config.iterations, lm["env_steps"], lm["steps_per_second"],
               lm["iteration_seconds"], lm["policy_lag"], Score(em, "eval_steps_to_win").c_str(),
               Score(em, "best_steps_to_win").c_str(), wall,
               silent.empty() ? "" : (" | silent: " + silent).c_str(),
               restarts.empty() ? "" : (" | " + restarts).c_str());
}

enum class Outcome { kFinished, kInterrupted, kChildExited };

// Follows the run until the learner is done and eval has scored its last weights, a child
// exits or dies past the restart bound (*cause says which and why), or a stop signal arrives.
StatusOr<Outcome> Follow(const TrainOptions& options, const core::TrainerConfig& config,
                         dds::Reader<mixture_msg_Metrics>& reader, ChildProcesses* children,
                         Supervisor* supervisor, std::string* cause) {
  const auto start = Clock::now();
  double last_iteration = -1;
  Metrics& latest = supervisor->latest();
  auto guid_of = [&reader](uint64_t handle) { return reader.MatchedWriterGuid(handle); };
  auto matched = [&reader](uint64_t handle) { return reader.IsMatchedWriter(handle); };
  while (true) {
    children->Poll();
    *cause = supervisor->OnExits();
    if (!cause->empty()) return Outcome::kChildExited;
    RETURN_IF_ERROR(supervisor->StartDue());
    if (dds::StopRequested()) return Outcome::kInterrupted;
    bool ready = false;
    RETURN_IF_ERROR(reader.Wait(DDS_MSECS(200), &ready));
    RETURN_IF_ERROR(reader.Take(64, [&](const mixture_msg_Metrics& m, const dds::SampleInfo& info) {
      if (!info.valid_data) return;
      const std::string source(m.source, strnlen(m.source, sizeof(m.source)));
      supervisor->OnMetrics(info.publication_handle, source, dds::MetricValues(m), guid_of);
    }).status());
    supervisor->Watch(matched);  // every watched child's process exists here
    auto& lm = latest["learner/0"];
    auto& em = latest["eval/0"];
    if (!lm.empty() && lm["iteration"] != last_iteration) {
      last_iteration = lm["iteration"];
      const double wall = std::chrono::duration<double>(Clock::now() - start).count();
      if (options.progress) PrintProgress(config, latest, wall, supervisor->Silent(), supervisor->Summary());
    }
    if (!lm.empty() && lm["done"] == 1 && !em.empty() && em["evaluated_version"] >= lm["policy_version"]) {
      return Outcome::kFinished;
    }
  }
}

// The summary's iterations, env steps and wall time from the learner's own RUN/metrics.csv,
// which must have reached the asked iterations (a Metrics sample is no proof of that).
StatusOr<TrainSummary> LearnerTotals(const core::TrainerConfig& config, const std::string& dir) {
  ASSIGN_OR_RETURN(const learner::MetricsCsvTotals t, learner::LastMetricsCsvRow(dir + "/metrics.csv"));
  if (t.iteration < config.iterations) {
    return FailedPreconditionError(dir + "/metrics.csv ends at iteration " + std::to_string(t.iteration) +
                                   " of " + std::to_string(config.iterations) + ": no summary written");
  }
  TrainSummary s;
  s.iterations = t.iteration;
  s.env_steps = t.env_steps;
  s.wall_seconds = t.wall_seconds;
  return s;
}

}  // namespace

Status CheckDistributedOptions(const DistributedOptions& d) {
  if (d.actors < 0 || d.actors > kMaxActors) {
    return InvalidArgumentError("--actors must be in [0, " + std::to_string(kMaxActors) + "]");
  }
  if (d.envs_per_actor < 0 || d.envs_per_actor > 4096) {
    return InvalidArgumentError("--envs-per-actor must be in [0, 4096]");
  }
  RETURN_IF_ERROR(dds::CheckDomain(d.domain));
  if (d.max_policy_lag < 0 || d.max_policy_lag > 1000000) {
    return InvalidArgumentError("--max-policy-lag must be in [0, 1000000]");
  }
  if (d.eval_repeats < 1 || d.eval_repeats > 1000) return InvalidArgumentError("--eval-repeats must be in [1, 1000]");
  if (d.max_restarts < 0 || d.max_restarts > 1000) return InvalidArgumentError("--max-restarts must be in [0, 1000]");
  if (!(d.silence_seconds >= 1 && d.silence_seconds <= 3600)) {
    return InvalidArgumentError("--silence-seconds must be in [1, 3600]");
  }
  if (!d.run_id.empty()) RETURN_IF_ERROR(dds::ValidateRunId(d.run_id));
  return Status::Ok();
}

// Steps: (1) check every option, (2) prepare the run directory (resume path, config, demos,
// run id), (3) join the run and send RUN, (4) start the roles, (5) follow the metrics,
// (6) Control STOP and stop / reap every child, (7) the final protocol and summary.json.
Status RunDistributed(const TrainOptions& options, const DistributedOptions& d) {
  RETURN_IF_ERROR(CheckDistributedOptions(d));
  // Before anything is written: a profile that is not loopback-only needs --secure or --insecure.
  if (d.secure_dir.empty()) RETURN_IF_ERROR(dds::CheckProfile());
  dds::InstallStopSignals();
  ASSIGN_OR_RETURN(const Plan plan, PrepareRun(options, d));
  if (d.prepare_only) {
    std::printf("%s\n", plan.run_id.c_str());
    return Status::Ok();
  }
  if (!d.secure_dir.empty()) {  // before this process's first DDS entity; children get their own
    setenv("CYCLONEDDS_URI", security::SecureRoleUri(plan.base_uri, d.secure_dir, "orchestrator").c_str(), 1);
  }
  ASSIGN_OR_RETURN(auto participant, dds::Participant::Create(d.domain, dds::RunPartition(plan.run_id)));
  ASSIGN_OR_RETURN(auto metrics_reader, dds::Reader<mixture_msg_Metrics>::Create(*participant));
  ASSIGN_OR_RETURN(auto control_writer, dds::Writer<mixture_msg_Control>::Create(*participant));
  auto send = [&](mixture_msg_Command command) {
    mixture_msg_Control c{};
    c.generation = dds::NowNs();
    c.command = command;
    return control_writer.Write(c);
  };
  // Children (and their restarts) take Control only from this writer (docs/security.md).
  if (const std::string guid = control_writer.Guid(); !guid.empty()) setenv("MIXTURE_CONTROL_WRITER", guid.c_str(), 1);
  RETURN_IF_ERROR(send(mixture_msg_COMMAND_RUN));
  ChildProcesses children(plan.dir + "/logs");
  Supervisor supervisor({plan.dir, plan.dir + "/logs"}, d.max_restarts, d.silence_seconds, &children);
  RETURN_IF_ERROR(StartRoles(options, d, plan, &children, &supervisor));
  if (options.progress) {
    std::fprintf(stderr, "train: run %s: replay, learner, %d actor(s) x %d envs, eval%s; logs in %s/logs\n",
                 plan.run_id.c_str(), plan.actors, plan.envs, d.secure_dir.empty() ? "" : " (DDS Security)",
                 plan.dir.c_str());
  }
  std::string first_exit;
  const StatusOr<Outcome> outcome = Follow(options, plan.config, metrics_reader, &children, &supervisor, &first_exit);
  (void)send(mixture_msg_COMMAND_STOP);
  children.Stop(60, 10);
  if (supervisor.refused_metrics() > 0) {
    LOG_WARN("train: refused {} Metrics samples of writers that are not this run's children", supervisor.refused_metrics());
  }
  if (!outcome.ok()) return outcome.status();
  if (*outcome == Outcome::kChildExited) return InternalError(first_exit);
  if (const std::string failed = children.FirstFailure(); !failed.empty()) return InternalError(failed);
  if (*outcome == Outcome::kInterrupted) {
    return UnavailableError("interrupted; the learner saved its state: continue with --resume " + plan.dir);
  }
  ASSIGN_OR_RETURN(TrainSummary s, LearnerTotals(plan.config, plan.dir));
  ASSIGN_OR_RETURN(s, FinishRun(plan.config, plan.dir, s));
  std::printf("%s\n%s\n", SummaryJson(s).c_str(), SummaryLine(s).c_str());
  return Status::Ok();
}

}  // namespace mixture::run
