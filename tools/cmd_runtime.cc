// The distributed roles (`actor`, `replay`, `learner`, `eval --run-id`), the `train`
// orchestrator that starts them as child processes, `top` (live metrics) and `plot`.
#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "actor/actor.h"
#include "checkpoint.pb.h"
#include "common/file_util.h"
#include "common/json.h"
#include "common/logging.h"
#include "common/messages.h"
#include "common/runtime.h"
#include "common/text_proto.h"
#include "envs/demo_io.h"
#include "learner/learner_service.h"
#include "learner/trainer.h"
#include "replay/service.h"
#include "study/plot.h"
#include "tools/commands.h"

namespace mixture::tools {
namespace {

using Clock = std::chrono::steady_clock;

struct RunFlags {
  std::string run_id;
  int domain = -1;
};

void AddRunFlags(CLI::App* cmd, RunFlags* f, bool required = true) {
  auto* o = cmd->add_option("--run-id", f->run_id, "run id (the DDS partition of the run)");
  if (required) o->required();
  cmd->add_option("--domain", f->domain, "DDS domain id (-1 = the configured default)")
      ->capture_default_str();
}

StatusOr<dds::RunAddress> Address(const RunFlags& f) {
  RETURN_IF_ERROR(dds::ValidateRunId(f.run_id));
  if (f.domain < -1 || f.domain > 232) return InvalidArgumentError("--domain must be in [-1, 232]");
  return dds::RunAddress{f.run_id, f.domain};
}

// --config FILE, or --preset/--method with the reference defaults.
StatusOr<learner::TrainerConfig> RoleConfig(const std::string& config, const std::string& preset,
                                            const std::string& method) {
  if (!config.empty()) {
    auto c = learner::LoadRunConfig(config);
    if (!c.ok()) return Status(c.status().code(), config + ": " + c.status().message());
    return c;
  }
  if (preset.empty() || method.empty()) {
    return InvalidArgumentError("give --config FILE (a run's config.pbtxt) or --preset and --method");
  }
  proto::TrainConfig file;
  ASSIGN_OR_RETURN(auto c, learner::ResolveTrainerConfig(file, preset, method));
  RETURN_IF_ERROR(learner::ValidateTrainerConfig(c));
  return c;
}

// ---- actor / replay / learner / eval roles ----

struct RoleFlags {
  RunFlags run;
  std::string config, preset, method, dir, demos;
  int id = 0, envs = 0, eval_repeats = 1, checkpoint_every = 1, threads = 1, blas_threads = 0, update_threads = 0;
  int64_t collect_steps = 512, steps_per_version = 0, capacity = 0, max_lag = 1, max_inserts = 0, max_chunks = 0;
  bool resume = false;
};

void AddConfigFlags(CLI::App* cmd, RoleFlags* f) {
  cmd->add_option("--config", f->config, "TrainConfig text proto (a run's config.pbtxt)");
  cmd->add_option("--preset", f->preset, "env preset (without --config)");
  cmd->add_option("--method", f->method, "method (without --config)");
}

Status RunActorRole(const RoleFlags& f) {
  actor::ActorOptions o;
  ASSIGN_OR_RETURN(o.run, Address(f.run));
  ASSIGN_OR_RETURN(o.config, RoleConfig(f.config, f.preset, f.method));
  if (f.id < 0) return InvalidArgumentError("--id must be >= 0");
  o.actor_id = f.id;
  o.num_envs = f.envs > 0 ? f.envs : o.config.num_envs;
  if (f.collect_steps <= 0) return InvalidArgumentError("--collect-steps must be > 0");
  o.collect_steps = f.collect_steps;
  o.max_chunks = f.max_chunks;
  if (f.steps_per_version < 0) return InvalidArgumentError("--steps-per-version must be >= 0");
  o.steps_per_version = f.steps_per_version;
  return actor::RunActor(o);
}

Status RunReplayRole(const RoleFlags& f) {
  replay::ReplayOptions o;
  ASSIGN_OR_RETURN(o.run, Address(f.run));
  ASSIGN_OR_RETURN(o.config, RoleConfig(f.config, f.preset, f.method));
  if (f.capacity < 0 || f.max_lag < 0 || f.max_inserts < 0) {
    return InvalidArgumentError("--capacity-steps, --max-policy-lag and --max-inserts-per-sample must be >= 0");
  }
  o.demo_file = f.demos;
  o.capacity_steps = f.capacity;
  o.max_policy_lag = f.max_lag;
  o.max_inserts_per_sample = f.max_inserts;
  return replay::RunReplay(o);
}

Status RunLearnerRole(const RoleFlags& f) {
  learner::LearnerServiceOptions o;
  ASSIGN_OR_RETURN(o.run, Address(f.run));
  if (f.dir.empty()) return InvalidArgumentError("--dir RUN_DIR is required");
  o.dir = f.dir;
  o.resume = f.resume;
  if (!f.resume) {
    const std::string cfg = f.config.empty() && f.preset.empty() ? f.dir + "/config.pbtxt" : f.config;
    ASSIGN_OR_RETURN(o.config, RoleConfig(cfg, f.preset, f.method));
  }
  if (f.checkpoint_every <= 0) return InvalidArgumentError("--checkpoint-every must be > 0");
  if (f.threads <= 0) return InvalidArgumentError("--threads must be > 0");
  if (f.blas_threads < 0) return InvalidArgumentError("--blas-threads must be >= 0");
  if (f.update_threads < 0) return InvalidArgumentError("--update-threads must be >= 0");
  o.checkpoint_every = f.checkpoint_every;
  o.max_policy_lag = f.max_lag;
  o.threads = f.threads;
  o.blas_threads = f.blas_threads;
  o.update_threads = f.update_threads;
  return learner::RunLearnerService(o);
}

// ---- train: the orchestrator ----

struct Child {
  std::string name, log;
  pid_t pid = -1;
  bool exited = false;
  int status = 0;
};

StatusOr<Child> Spawn(const std::string& name, const std::vector<std::string>& args,
                      const std::string& log_dir) {
  Child c;
  c.name = name;
  c.log = log_dir + "/" + name + ".log";
  std::vector<char*> argv;
  static std::string self = std::filesystem::read_symlink("/proc/self/exe").string();
  argv.push_back(const_cast<char*>(self.c_str()));
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  const pid_t parent = getpid();
  const pid_t pid = fork();
  if (pid < 0) return InternalError("fork failed for " + name);
  if (pid == 0) {
    prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (getppid() != parent) _exit(1);
    const int fd = open(c.log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    if (fd >= 0) { dup2(fd, 1); dup2(fd, 2); close(fd); }
    setpgid(0, 0);  // Ctrl-C reaches only the orchestrator, which stops the children
    execv(argv[0], argv.data());
    _exit(127);
  }
  c.pid = pid;
  return c;
}

std::string Describe(const Child& c) {
  if (WIFSIGNALED(c.status)) return c.name + " was killed by signal " + std::to_string(WTERMSIG(c.status));
  return c.name + " exited with status " + std::to_string(WEXITSTATUS(c.status));
}

std::string LastLine(const std::string& path) {
  auto text = ReadFile(path);
  if (!text.ok()) return "";
  std::istringstream in(*text);
  std::string line, last;
  while (std::getline(in, line)) if (!line.empty()) last = line;
  return last;
}

std::string MakeRunId(const std::string& dir) {
  std::string base = std::filesystem::path(dir).filename().string();
  if (base.empty()) base = "run";
  std::string clean;
  for (char c : base) clean += (std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_') ? c : '-';
  char suffix[24];
  std::snprintf(suffix, sizeof(suffix), "-%x%04x", static_cast<unsigned>(dds::NowNs() / 1000000 & 0xffffff),
                static_cast<unsigned>(getpid() & 0xffff));
  return clean.substr(0, 32) + suffix;
}

}  // namespace

Status RunDistributedTrain(learner::TrainOptions options, const DistributedFlags& d) {
  dds::InstallStopSignals();
  const std::string dir = options.out_dir;
  learner::TrainerConfig config;
  if (options.resume && !std::filesystem::is_directory(dir)) {
    return NotFoundError(dir + ": no such run directory");
  }
  RETURN_IF_ERROR(MakeDirs(dir + "/logs"));
  if (options.resume) {
    RecoverDirectory(dir + "/state");
    proto::CheckpointManifest m;
    RETURN_IF_ERROR(LoadTextProto(dir + "/state/manifest.pbtxt", &m));
    ASSIGN_OR_RETURN(config, learner::CheckpointTrainerConfig(m.config(), dir + "/state/manifest.pbtxt"));
  } else {
    config = options.config;
    if (std::filesystem::exists(dir + "/state")) {
      return FailedPreconditionError(dir + " already holds a run (use --resume, or another --out)");
    }
  }
  RETURN_IF_ERROR(learner::ValidateTrainerConfig(config));
  if (d.actors < 0) return InvalidArgumentError("--actors must be >= 0");
  const int actors = config.method == learner::Method::kBcDc ? 0 : d.actors;
  if (actors == 0 && config.method != learner::Method::kBcDc) {
    return InvalidArgumentError("--actors must be >= 1 for online methods");
  }
  const int envs = d.envs_per_actor > 0 ? d.envs_per_actor
                                        : std::max(1, config.num_envs / std::max(1, actors));
  ASSIGN_OR_RETURN(auto spec, envs::MakeEnvSpec(config.preset));
  RETURN_IF_ERROR(learner::WriteRunConfig(config, dir));
  std::string demos;
  if (learner::NeedsDemos(config)) {
    ASSIGN_OR_RETURN(demos, learner::PrepareDemoFile(config, spec, dir));
    // The learner's whole expert set, live demonstrations included (written whenever it grew):
    // a resumed run starts its replay with it, so that every live episode is kept.
    const std::string expert = dir + "/expert.demo";
    if (options.resume && std::filesystem::exists(expert)) {
      demos = expert;
      if (options.progress) std::fprintf(stderr, "train: the replay starts with %s\n", expert.c_str());
    }
  }
  const std::string run_id = d.run_id.empty() ? MakeRunId(dir) : d.run_id;
  RETURN_IF_ERROR(dds::ValidateRunId(run_id));
  RETURN_IF_ERROR(WriteFileAtomically(dir + "/run_id", run_id + "\n"));
  if (d.prepare_only) {
    std::printf("%s\n", run_id.c_str());
    return Status::Ok();
  }
  const std::string cfg = dir + "/config.pbtxt";

  ASSIGN_OR_RETURN(auto participant, dds::Participant::Create(d.domain, dds::RunPartition(run_id)));
  ASSIGN_OR_RETURN(auto metrics_reader, dds::Reader<mixture_msg_Metrics>::Create(*participant));
  ASSIGN_OR_RETURN(auto control_writer, dds::Writer<mixture_msg_Control>::Create(*participant));
  auto send = [&](mixture_msg_Command cmd) {
    mixture_msg_Control c{};
    c.generation = dds::NowNs();
    c.command = cmd;
    return control_writer.Write(c);
  };
  RETURN_IF_ERROR(send(mixture_msg_COMMAND_RUN));

  const std::vector<std::string> common = {"--run-id", run_id, "--domain", std::to_string(d.domain)};
  auto with = [&](std::vector<std::string> head, const std::vector<std::string>& tail) {
    head.insert(head.end(), common.begin(), common.end());
    head.insert(head.end(), tail.begin(), tail.end());
    return head;
  };
  std::vector<Child> children;
  const std::string logs = dir + "/logs";
  if (d.max_policy_lag < 0) return InvalidArgumentError("--max-policy-lag must be >= 0");
  const std::string lag = std::to_string(d.max_policy_lag);
  std::vector<std::string> replay_args = {"--config", cfg, "--max-policy-lag", lag};
  if (!demos.empty()) { replay_args.push_back("--demos"); replay_args.push_back(demos); }
  ASSIGN_OR_RETURN(Child rc, Spawn("replay", with({"replay"}, replay_args), logs));
  children.push_back(rc);
  std::vector<std::string> learner_args = {"--dir", dir, "--max-policy-lag", lag,
                                           "--threads", std::to_string(options.threads),
                                           "--blas-threads", std::to_string(options.blas_threads),
                                           "--update-threads", std::to_string(options.update_threads)};
  if (options.resume) learner_args.push_back("--resume");
  ASSIGN_OR_RETURN(Child lc, Spawn("learner", with({"learner"}, learner_args), logs));
  children.push_back(lc);
  // Every actor may produce a whole iteration's data per version, so that any single
  // survivor keeps the learner going when the others die; the surplus is used at lag 1 or
  // throttled by the replay.
  const int64_t per_version = config.rollout_steps;
  for (int i = 0; i < actors; ++i) {
    ASSIGN_OR_RETURN(Child ac, Spawn("actor-" + std::to_string(i),
                                     with({"actor"}, {"--config", cfg, "--id", std::to_string(i),
                                                      "--envs", std::to_string(envs),
                                                      "--steps-per-version", std::to_string(per_version)}),
                                     logs));
    children.push_back(ac);
  }
  if (d.eval_repeats < 1) return InvalidArgumentError("--eval-repeats must be >= 1");
  ASSIGN_OR_RETURN(Child ec, Spawn("eval", with({"eval"}, {"--dir", dir, "--eval-repeats",
                                                           std::to_string(d.eval_repeats)}), logs));
  children.push_back(ec);
  if (options.progress) {
    std::fprintf(stderr, "train: run %s: replay, learner, %d actor(s) x %d envs, eval; logs in %s\n",
                 run_id.c_str(), actors, envs, logs.c_str());
  }

  std::map<std::string, std::map<std::string, double>> latest;
  const auto start = Clock::now();
  double last_iteration = -1;
  Status failure;
  bool interrupted = false, finished = false;
  auto poll_children = [&]() {
    for (auto& c : children) {
      if (c.exited) continue;
      int st = 0;
      if (waitpid(c.pid, &st, WNOHANG) == c.pid) {
        c.exited = true;
        c.status = st;
      }
    }
  };
  while (true) {
    poll_children();
    for (const auto& c : children) {
      if (c.exited && failure.ok()) {
        failure = InternalError(Describe(c) + " (" + c.log + ": " + LastLine(c.log) + ")");
      }
    }
    if (!failure.ok()) break;
    if (dds::StopRequested()) { interrupted = true; break; }
    bool ready = false;
    RETURN_IF_ERROR(metrics_reader.Wait(DDS_MSECS(200), &ready));
    RETURN_IF_ERROR(metrics_reader.Take(64, [&](const mixture_msg_Metrics& m, const dds::SampleInfo& info) {
      if (!info.valid_data) return;
      latest[std::string(m.source, strnlen(m.source, sizeof(m.source)))] = dds::MetricValues(m);
    }).status());
    auto& lm = latest["learner/0"];
    auto& em = latest["eval/0"];
    if (!lm.empty() && lm["iteration"] != last_iteration) {
      last_iteration = lm["iteration"];
      if (options.progress) {
        const double wall = std::chrono::duration<double>(Clock::now() - start).count();
        std::fprintf(stderr,
                     "it %4.0f/%d | steps %9.0f | %7.0f steps/s | %.2f s/it | lag %.0f | "
                     "eval %s (best %s) | %.0f s\n",
                     lm["iteration"], config.iterations, lm["env_steps"], lm["steps_per_second"],
                     lm["iteration_seconds"], lm["policy_lag"],
                     em.count("eval_steps_to_win") && em["eval_steps_to_win"] >= 0
                         ? std::to_string(em["eval_steps_to_win"]).substr(0, 6).c_str() : "-",
                     em.count("best_steps_to_win") && em["best_steps_to_win"] >= 0
                         ? std::to_string(em["best_steps_to_win"]).substr(0, 6).c_str() : "-",
                     wall);
      }
    }
    if (!lm.empty() && lm["done"] == 1 && !em.empty() &&
        em["evaluated_version"] >= lm["policy_version"]) {
      finished = true;
      break;
    }
  }
  // Stop every child: Control STOP, then SIGTERM, then SIGKILL.
  (void)send(mixture_msg_COMMAND_STOP);
  auto wait_all = [&](double seconds) {
    const auto t0 = Clock::now();
    while (std::chrono::duration<double>(Clock::now() - t0).count() < seconds) {
      poll_children();
      bool all = true;
      for (auto& c : children) all &= c.exited;
      if (all) return true;
      usleep(50000);
    }
    return false;
  };
  if (!wait_all(60)) {
    for (auto& c : children) if (!c.exited) kill(c.pid, SIGTERM);
    if (!wait_all(10)) for (auto& c : children) if (!c.exited) kill(c.pid, SIGKILL);
    wait_all(5);
  }
  for (const auto& c : children) {
    if (failure.ok() && (!WIFEXITED(c.status) || WEXITSTATUS(c.status) != 0)) {
      failure = InternalError(Describe(c) + " (" + c.log + ": " + LastLine(c.log) + ")");
    }
  }
  if (!failure.ok()) return failure;
  if (interrupted || !finished) {
    return UnavailableError("interrupted; the learner saved its state: continue with --resume " + dir);
  }
  learner::TrainSummary s;
  s.iterations = static_cast<int64_t>(latest["learner/0"]["iteration"]);
  s.env_steps = static_cast<int64_t>(latest["learner/0"]["env_steps"]);
  s.wall_seconds = latest["learner/0"]["wall_seconds"];
  ASSIGN_OR_RETURN(s, learner::FinishRun(config, dir, s));
  std::printf("%s\n%s\n", learner::SummaryJson(s).c_str(), learner::SummaryLine(s).c_str());
  return Status::Ok();
}

namespace {

// ---- top ----

struct TopFlags {
  RunFlags run;
  std::string csv;
  bool once = false, json = false;
  double interval = 1.0, wait = 3.0;
};

struct Seen {
  std::string role;
  int64_t step = 0, wall_ns = 0;
  std::map<std::string, double> values;
  Clock::time_point received;
};

std::string Num(const std::map<std::string, double>& v, const char* key, const char* fmt = "%.4g") {
  auto it = v.find(key);
  if (it == v.end()) return "-";
  char buf[32];
  std::snprintf(buf, sizeof(buf), fmt, it->second);
  return buf;
}

std::string Table(const std::map<std::string, Seen>& seen) {
  std::string out;
  char line[512];
  std::snprintf(line, sizeof(line), "%-12s %-8s %6s %9s %10s %6s %9s %10s %8s %9s %7s %9s\n", "source",
                "role", "age_s", "step", "rate/s", "lag", "queue", "pol_loss", "bc_loss", "last_eval",
                "expert", "live/rej");
  out += line;
  for (const auto& [source, s] : seen) {
    const auto& v = s.values;
    const double age = std::chrono::duration<double>(Clock::now() - s.received).count();
    std::string rate = v.count("steps_per_second") ? Num(v, "steps_per_second", "%.0f")
                                                   : Num(v, "ingest_steps_per_second", "%.0f");
    std::string lag = v.count("policy_lag") ? Num(v, "policy_lag", "%.0f") : Num(v, "max_policy_lag", "%.0f");
    // Expert episodes (replay: its table, learner: the set it trains on) and the live
    // episodes received / rejected since the process started.
    const std::string live = v.count("live_episodes")
                                 ? Num(v, "live_episodes", "%.0f") + "/" + Num(v, "live_rejected", "%.0f")
                                 : "-";
    std::snprintf(line, sizeof(line), "%-12s %-8s %6.1f %9lld %10s %6s %9s %10s %8s %9s %7s %9s\n",
                  source.c_str(), s.role.c_str(), age, static_cast<long long>(s.step), rate.c_str(),
                  lag.c_str(), Num(v, "online_steps", "%.0f").c_str(), Num(v, "policy_loss").c_str(),
                  Num(v, "bc_loss").c_str(), Num(v, "eval_steps_to_win", "%.3f").c_str(),
                  Num(v, "expert_episodes", "%.0f").c_str(), live.c_str());
    out += line;
  }
  return out;
}

Status RunTop(const TopFlags& f) {
  ASSIGN_OR_RETURN(dds::RunAddress run, Address(f.run));
  if (f.interval <= 0 || f.wait <= 0) return InvalidArgumentError("--interval and --wait must be > 0");
  dds::InstallStopSignals();
  ASSIGN_OR_RETURN(auto participant, dds::Participant::Create(run.domain, dds::RunPartition(run.run_id)));
  ASSIGN_OR_RETURN(auto reader, dds::Reader<mixture_msg_Metrics>::Create(*participant));
  std::FILE* csv = nullptr;
  if (!f.csv.empty()) {
    const bool fresh = !std::filesystem::exists(f.csv);
    csv = std::fopen(f.csv.c_str(), "a");
    if (!csv) return NotFoundError("cannot open --csv " + f.csv);
    if (fresh) std::fprintf(csv, "wall_seconds,source,role,step,metric,value\n");
  }
  std::map<std::string, Seen> seen;
  const auto start = Clock::now();
  auto last_draw = Clock::now();
  while (!dds::StopRequested()) {
    bool ready = false;
    RETURN_IF_ERROR(reader.Wait(DDS_MSECS(100), &ready));
    RETURN_IF_ERROR(reader.Take(64, [&](const mixture_msg_Metrics& m, const dds::SampleInfo& info) {
      if (!info.valid_data) return;
      Seen& s = seen[std::string(m.source, strnlen(m.source, sizeof(m.source)))];
      s.role = std::string(m.role, strnlen(m.role, sizeof(m.role)));
      s.step = m.step;
      s.wall_ns = m.wall_ns;
      s.values = dds::MetricValues(m);
      s.received = Clock::now();
      if (csv) {
        for (const auto& [k, v] : s.values) {
          std::fprintf(csv, "%.3f,%s,%s,%lld,%s,%.9g\n", m.wall_ns / 1e9, m.source, s.role.c_str(),
                       static_cast<long long>(m.step), k.c_str(), v);
        }
      }
    }).status());
    const double elapsed = std::chrono::duration<double>(Clock::now() - start).count();
    if (f.once) {
      if (elapsed < f.wait) continue;
      if (f.json) {
        JsonObject all;
        std::string body = "{";
        bool first = true;
        for (const auto& [source, s] : seen) {
          JsonObject o;
          o.Add("role", s.role).Add("step", static_cast<long long>(s.step));
          o.Add("wall_seconds", s.wall_ns / 1e9);
          for (const auto& [k, v] : s.values) o.Add(k, std::isfinite(v) ? v : -1.0);
          body += (first ? "\"" : ",\"") + source + "\":" + o.ToString();
          first = false;
        }
        std::printf("%s}\n", body.c_str());
      } else {
        std::printf("%s", Table(seen).c_str());
      }
      break;
    }
    if (std::chrono::duration<double>(Clock::now() - last_draw).count() >= f.interval) {
      last_draw = Clock::now();
      std::printf("\033[H\033[2Jrun %s — %zu processes — %.0f s\n%s", run.run_id.c_str(), seen.size(),
                  elapsed, Table(seen).c_str());
      std::fflush(stdout);
      if (csv) std::fflush(csv);
    }
  }
  if (csv) std::fclose(csv);
  if (f.once && seen.empty()) return UnavailableError("no process of run " + run.run_id + " published metrics within --wait");
  return Status::Ok();
}

// ---- plot ----

struct PlotFlags {
  std::string csv, out, title;
};

std::vector<std::string> SplitCsv(const std::string& line) {
  std::vector<std::string> out;
  std::string cell;
  std::istringstream in(line);
  while (std::getline(in, cell, ',')) out.push_back(cell);
  if (!line.empty() && line.back() == ',') out.push_back("");
  return out;
}

// Points (env steps, steps-to-win) from a trainer metrics.csv, an eval service evals.csv, or
// a `top --csv` recording (the eval rows).
StatusOr<std::vector<std::pair<double, double>>> CurvePoints(const std::string& path) {
  ASSIGN_OR_RETURN(std::string text, ReadFile(path));
  std::istringstream in(text);
  std::string line;
  if (!std::getline(in, line)) return InvalidArgumentError(path + ": empty file");
  const auto header = SplitCsv(line);
  auto col = [&](const std::string& name) {
    for (size_t i = 0; i < header.size(); ++i) if (header[i] == name) return static_cast<int>(i);
    return -1;
  };
  std::vector<std::pair<double, double>> pts;
  int row = 1;
  if (col("metric") >= 0 && col("value") >= 0) {  // top --csv (long format)
    const int src = col("source"), step = col("step"), metric = col("metric"), value = col("value");
    std::map<std::pair<std::string, long long>, std::pair<double, double>> evals;  // (source, step)
    while (std::getline(in, line)) {
      ++row;
      const auto c = SplitCsv(line);
      if (c.size() < header.size()) return InvalidArgumentError(path + ":" + std::to_string(row) + ": short row");
      if (c[src].rfind("eval/", 0) != 0) continue;
      auto& p = evals[{c[src], std::atoll(c[step].c_str())}];
      if (c[metric] == "eval_env_steps") p.first = std::atof(c[value].c_str());
      if (c[metric] == "eval_steps_to_win") p.second = std::atof(c[value].c_str());
    }
    for (const auto& [k, p] : evals) if (k.second >= 0 && p.second > 0) pts.push_back(p);
  } else {
    const int x = col("env_steps");
    int y = col("eval_steps_to_win");
    if (x < 0 || y < 0) {
      return InvalidArgumentError(path + ": needs columns env_steps and eval_steps_to_win "
                                  "(metrics.csv, evals.csv) or a `mixture top --csv` recording");
    }
    while (std::getline(in, line)) {
      ++row;
      const auto c = SplitCsv(line);
      if (static_cast<int>(c.size()) <= std::max(x, y)) {
        return InvalidArgumentError(path + ":" + std::to_string(row) + ": short row");
      }
      if (c[y].empty()) continue;
      pts.emplace_back(std::atof(c[x].c_str()), std::atof(c[y].c_str()));
    }
  }
  std::sort(pts.begin(), pts.end());
  if (pts.empty()) return InvalidArgumentError(path + ": no evaluations to plot");
  return pts;
}

// gnuplot runs without a shell (study::RunProgram: fork + exec), reads the script and the data
// inline on its stdin and writes the PNG to its stdout; the title is escaped as a gnuplot string,
// so no path or title reaches a command line.
Status RunPlot(const PlotFlags& f) {
  ASSIGN_OR_RETURN(auto pts, CurvePoints(f.csv));
  std::string script =
      "set terminal pngcairo size 900,560\nset output\nset grid\n"
      "set xlabel 'environment steps'\nset ylabel 'steps to win (lower is better)'\n"
      "set title " + study::GnuplotString(f.title.empty() ? f.csv : f.title) + " noenhanced\n"
      "plot '-' using 1:2 with linespoints title 'evaluation (100 episodes)'\n";
  for (const auto& [x, y] : pts) script += std::to_string(x) + " " + std::to_string(y) + "\n";
  script += "e\n";
  auto png = study::RunProgram({"gnuplot"}, script);
  if (!png.ok()) {
    return Status(png.status().code(), png.status().message() + " (install gnuplot-nox: deploy/setup.sh)");
  }
  RETURN_IF_ERROR(WriteFileAtomically(f.out, *png));
  std::printf("plot: %zu evaluations -> %s\n", pts.size(), f.out.c_str());
  return Status::Ok();
}

}  // namespace

std::function<bool(Status*)> AddEvalRoleFlags(CLI::App* eval) {
  auto ef = std::make_shared<RoleFlags>();
  AddRunFlags(eval, &ef->run, /*required=*/false);
  eval->add_option("--dir", ef->dir, "role mode: run directory (best/ and evals.csv are written)");
  eval->add_option("--config", ef->config, "role mode: TrainConfig (default DIR/config.pbtxt)");
  eval->add_option("--eval-repeats", ef->eval_repeats,
                   "role mode: repeats of eval_episodes per evaluation (1 = checkpoint selection "
                   "as in process, 10 = the final protocol)")->capture_default_str();
  return [ef](Status* result) {
    if (ef->run.run_id.empty()) return false;  // checkpoint mode
    *result = [&]() -> Status {
      actor::EvalServiceOptions o;
      ASSIGN_OR_RETURN(o.run, Address(ef->run));
      if (ef->dir.empty()) return InvalidArgumentError("eval --run-id needs --dir RUN_DIR");
      o.dir = ef->dir;
      if (ef->eval_repeats < 1) return InvalidArgumentError("--eval-repeats must be >= 1");
      o.repeats = ef->eval_repeats;
      ASSIGN_OR_RETURN(o.config, RoleConfig(ef->config.empty() ? ef->dir + "/config.pbtxt" : ef->config, "", ""));
      return actor::RunEvalService(o);
    }();
    return true;
  };
}

namespace {

struct PublishFlags {
  RunFlags run;
  std::string file;
  int source_id = 0;
  double wait = 30;
};

// Publishes a demo file's episodes on the Demonstration topic (transient-local: a replay
// that joins later still gets them while this process lives; it waits for one reader).
Status RunPublishDemos(const PublishFlags& f) {
  ASSIGN_OR_RETURN(dds::RunAddress run, Address(f.run));
  if (f.source_id < 0) return InvalidArgumentError("--source-id must be >= 0");
  ASSIGN_OR_RETURN(envs::Demonstrations demos, envs::ReadDemoFile(f.file, nullptr));
  ASSIGN_OR_RETURN(auto p, dds::Participant::Create(run.domain, dds::RunPartition(run.run_id)));
  ASSIGN_OR_RETURN(auto writer, dds::Writer<mixture_msg_Demonstration>::Create(*p));
  Status matched = writer.WaitForReaders(1, static_cast<int64_t>(f.wait * 1e9));
  if (!matched.ok()) return UnavailableError("no replay of run " + run.run_id + " within --wait");
  for (size_t i = 0; i < demos.episodes.size(); ++i) {
    mixture_msg_Demonstration m;
    dds::ToMessage(demos.episodes[i], f.source_id, static_cast<int64_t>(i), demos.header, &m);
    RETURN_IF_ERROR(writer.Write(m));
  }
  dds_sleepfor(DDS_SECS(1));  // let the reliable writer deliver before the participant goes
  std::printf("published %zu demonstration episodes of %s to run %s\n", demos.episodes.size(),
              f.file.c_str(), run.run_id.c_str());
  return Status::Ok();
}

}  // namespace

void RegisterRuntimeCommands(CLI::App& app, Status* result) {
  auto dp = std::make_shared<PublishFlags>();
  auto* publish = app.add_subcommand("publish-demos", "send a demo file's episodes to a run's replay (live Demonstration samples)");
  AddRunFlags(publish, &dp->run);
  publish->add_option("--file", dp->file, "demonstration file")->required();
  publish->add_option("--source-id", dp->source_id,
                      "id of this demonstration source: episode i is \"ID:i\", and the replay keeps each "
                      "once (give every file its own id)")->capture_default_str();
  publish->add_option("--wait", dp->wait, "seconds to wait for the replay")->capture_default_str();
  publish->callback([dp, result] { *result = RunPublishDemos(*dp); });

  auto af = std::make_shared<RoleFlags>();
  auto* actor = app.add_subcommand("actor", "distributed role: step envs with the newest policy, publish trajectories");
  AddRunFlags(actor, &af->run);
  AddConfigFlags(actor, af.get());
  actor->add_option("--id", af->id, "actor id (unique within the run)")->capture_default_str();
  actor->add_option("--envs", af->envs, "env copies (0 = the config's num_envs)")->capture_default_str();
  actor->add_option("--collect-steps", af->collect_steps, "team steps per collection")->capture_default_str();
  actor->add_option("--steps-per-version", af->steps_per_version,
                    "team steps published per policy version (0 = rollout_steps)")->capture_default_str();
  actor->add_option("--max-chunks", af->max_chunks, "stop after N chunks (0 = until STOP)")->capture_default_str();
  actor->callback([af, result] { *result = RunActorRole(*af); });

  auto rf = std::make_shared<RoleFlags>();
  auto* replay = app.add_subcommand("replay", "distributed role: online and expert tables, serves sample batches");
  AddRunFlags(replay, &rf->run);
  AddConfigFlags(replay, rf.get());
  replay->add_option("--demos", rf->demos, "demonstration file for the expert table");
  replay->add_option("--capacity-steps", rf->capacity, "online table bound in team steps (0 = 4 x rollout_steps)")
      ->capture_default_str();
  replay->add_option("--max-policy-lag", rf->max_lag, "drop chunks this many versions behind")->capture_default_str();
  replay->add_option("--max-inserts-per-sample", rf->max_inserts,
                     "team steps inserted between samples before backpressure (0 = 2 x rollout_steps)")
      ->capture_default_str();
  replay->callback([rf, result] { *result = RunReplayRole(*rf); });

  auto lf = std::make_shared<RoleFlags>();
  auto* learner = app.add_subcommand("learner", "distributed role: training iterations, broadcasts weights, checkpoints");
  AddRunFlags(learner, &lf->run);
  AddConfigFlags(learner, lf.get());
  learner->add_option("--dir", lf->dir, "run directory (config.pbtxt, state/)")->required();
  learner->add_flag("--resume", lf->resume, "continue from DIR/state with the same version numbering");
  learner->add_option("--checkpoint-every", lf->checkpoint_every, "iterations between checkpoints")->capture_default_str();
  learner->add_option("--max-policy-lag", lf->max_lag, "oldest policy version accepted, behind the current")
      ->capture_default_str();
  learner->add_option("--threads", lf->threads, "LibTorch threads")->capture_default_str();
  learner->add_option("--blas-threads", lf->blas_threads, "OpenBLAS threads (0 = default)")->capture_default_str();
  learner->add_option("--update-threads", lf->update_threads, "threads per PPO minibatch (0 = the config's)")
      ->capture_default_str();
  learner->callback([lf, result] { *result = RunLearnerRole(*lf); });

  auto tf = std::make_shared<TopFlags>();
  auto* top = app.add_subcommand("top", "live metrics of every process of a run");
  AddRunFlags(top, &tf->run);
  top->add_option("--csv", tf->csv, "append every received metric to this CSV");
  top->add_flag("--once", tf->once, "print one snapshot after --wait seconds and exit");
  top->add_flag("--json", tf->json, "with --once: one JSON object keyed by source");
  top->add_option("--interval", tf->interval, "seconds between refreshes")->capture_default_str();
  top->add_option("--wait", tf->wait, "with --once: seconds to collect")->capture_default_str();
  top->callback([tf, result] { *result = RunTop(*tf); });

  auto pf = std::make_shared<PlotFlags>();
  auto* plot = app.add_subcommand("plot", "learning curve (steps-to-win vs env steps) as PNG, with gnuplot");
  plot->add_option("--csv", pf->csv, "metrics.csv, evals.csv or a `top --csv` recording")->required();
  plot->add_option("--out", pf->out, "PNG file")->required();
  plot->add_option("--title", pf->title, "plot title");
  plot->callback([pf, result] { *result = RunPlot(*pf); });
}

}  // namespace mixture::tools
