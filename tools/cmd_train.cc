// `mixture train` (in-process training run) and `mixture eval` (the §8.4 protocol on a
// checkpoint).
#include <cstdio>
#include <memory>
#include <string>

#include "checkpoint.pb.h"
#include "common/json.h"
#include "common/text_proto.h"
#include "config.pb.h"
#include "core/env_spec.h"
#include "actor/evaluator.h"
#include "learner/threads.h"
#include "run/orchestrator.h"
#include "run/trainer.h"
#include "model/weights_file.h"
#include "tools/commands.h"
#include "tools/run_flags.h"

namespace mixture::tools {
namespace {

struct TrainFlags {
  std::string preset, method, config, out, resume;
  int iterations = 0, envs = 0, threads = 1, blas_threads = 0, update_threads = 0;
  uint64_t seed = 0;
  int64_t stop_after = 0;
  bool quiet = false, inprocess = false;
  run::DistributedOptions dist;
};

Status RunTrain(const CLI::App& cmd, const TrainFlags& f) {
  // The learner role's check: --prepare must not accept what the roles would refuse.
  RETURN_IF_ERROR(CheckThreadFlags(f.threads, f.blas_threads, f.update_threads));
  if (f.inprocess && !f.dist.secure_dir.empty()) {
    return InvalidArgumentError("--secure is for distributed runs (without --inprocess)");
  }
  if (f.inprocess && f.dist.prepare_only) {
    return InvalidArgumentError("--prepare is for distributed runs (without --inprocess)");
  }
  if (!f.inprocess) RETURN_IF_ERROR(run::CheckDistributedOptions(f.dist));
  run::TrainOptions options;
  options.progress = !f.quiet;
  options.stop_after = f.stop_after;
  if (!f.resume.empty()) {
    options.resume = true;
    options.out_dir = f.resume;
  } else {
    if (f.out.empty()) return InvalidArgumentError("--out DIR is required (or --resume DIR)");
    options.out_dir = f.out;
    proto::TrainConfig file;
    if (!f.config.empty()) RETURN_IF_ERROR(LoadTextProto(f.config, &file));
    if (cmd.get_option("--iterations")->count()) file.set_iterations(f.iterations);
    if (cmd.get_option("--envs")->count()) file.set_num_envs(f.envs);
    if (cmd.get_option("--seed")->count()) file.set_seed(f.seed);
    auto config = core::ResolveTrainerConfig(file, f.preset, f.method);
    if (!config.ok()) {
      return Status(config.status().code(),
                    (f.config.empty() ? "" : f.config + ": ") + config.status().message());
    }
    options.config = *config;
  }
  options.threads = f.threads;
  options.blas_threads = f.blas_threads;
  options.update_threads = f.update_threads;
  if (!f.inprocess) {
    if (f.stop_after > 0) return InvalidArgumentError("--stop-after needs --inprocess");
    return run::RunDistributed(options, f.dist);
  }
  ASSIGN_OR_RETURN(run::TrainSummary s, run::Train(options));
  if (s.preset.empty()) {
    std::printf("stopped after iteration %lld; continue with --resume %s\n",
                static_cast<long long>(s.iterations), options.out_dir.c_str());
    return Status::Ok();
  }
  std::printf("%s\n%s\n", run::SummaryJson(s).c_str(), run::SummaryLine(s).c_str());
  return Status::Ok();
}

struct EvalFlags {
  std::string checkpoint;
  int episodes = 100, repeats = 10;
  uint64_t seed = 0;
  bool json = false;
};

Status RunEval(const EvalFlags& f) {
  if (f.checkpoint.empty()) return InvalidArgumentError("give --checkpoint DIR (or --run-id ID --dir DIR for the eval role)");
  model::SetComputeThreads(1);
  proto::CheckpointManifest manifest;
  RETURN_IF_ERROR(LoadTextProto(f.checkpoint + "/manifest.pbtxt", &manifest));
  ASSIGN_OR_RETURN(auto config, core::CheckpointTrainerConfig(manifest.config(),
                                                                 f.checkpoint + "/manifest.pbtxt"));
  ASSIGN_OR_RETURN(auto spec, core::MakeEnvSpec(config.preset));
  ASSIGN_OR_RETURN(auto weights, model::ReadWeightsFile(f.checkpoint + "/weights.bin"));
  if (f.episodes <= 0 || f.repeats <= 0) return InvalidArgumentError("--episodes and --repeats must be > 0");
  actor::Evaluator evaluator(spec, config.model);
  Status st = evaluator.SetWeights(weights);
  if (!st.ok()) return Status(st.code(), f.checkpoint + ": " + st.message());
  const actor::ProtocolResult p = evaluator.RunProtocol(f.episodes, f.repeats, f.seed);
  JsonObject o;
  o.Add("preset", config.preset).Add("method", core::MethodName(config.method));
  o.Add("seed", static_cast<long long>(config.seed));
  o.Add("iterations", static_cast<long long>(manifest.iteration()));
  o.Add("env_steps", static_cast<long long>(manifest.env_steps()));
  o.Add("wall_seconds", manifest.wall_seconds());
  o.Add("steps_to_win_mean", p.steps_to_win_mean).Add("steps_to_win_std", p.steps_to_win_std);
  o.Add("win_rate", p.win_rate);
  if (f.json) {
    std::printf("%s\n", o.ToString().c_str());
  } else {
    std::printf("%s %s: steps-to-win %.3f +- %.3f over %d x %d episodes, win rate %.3f\n",
                config.preset.c_str(), core::MethodName(config.method), p.steps_to_win_mean,
                p.steps_to_win_std, f.repeats, f.episodes, p.win_rate);
  }
  return Status::Ok();
}

// The flags of a distributed run (run::DistributedOptions).
void AddDistributedFlags(CLI::App* train, run::DistributedOptions* d) {
  train->add_option("--actors", d->actors, "actor processes")->capture_default_str();
  train->add_option("--envs-per-actor", d->envs_per_actor, "env copies per actor (0 = num_envs / actors)")
      ->capture_default_str();
  train->add_option("--run-id", d->run_id, "run id / DDS partition (default: from --out)");
  train->add_flag("--prepare", d->prepare_only,
                  "only write DIR/config.pbtxt, the demos and DIR/run_id (prints the run id); "
                  "deploy/launch-local.sh starts the roles");
  train->add_option("--max-policy-lag", d->max_policy_lag,
                    "oldest policy version trained on, behind the learner (0 = on-policy, like --inprocess)")
      ->capture_default_str();
  train->add_option("--eval-repeats", d->eval_repeats,
                    "distributed: repeats of eval_episodes per periodic evaluation (10 = the §8.4 "
                    "protocol at every evaluation)")->capture_default_str();
  train->add_option("--domain", d->domain, "DDS domain id (-1 = configured default)")->capture_default_str();
  train->add_option("--max-restarts", d->max_restarts,
                    "distributed: restarts of one child killed by a signal within 10 min, back-off "
                    "doubling from 1 s (0 = a dead child stops the run)")->capture_default_str();
  train->add_option("--silence-seconds", d->silence_seconds,
                    "distributed: a child silent this long whose DDS lease expired (stopped, frozen) "
                    "is killed and restarted; replay and actors also after 3x this, the learner after "
                    "max(6x this, 3x its longest iteration)")->capture_default_str();
  auto* secure = train->add_option("--secure", d->secure_dir,
                                   "DDS Security: every process joins with its role's identity from this "
                                   "directory (made by deploy/secure-run.sh; docs/security.md)");
  AddInsecureFlag(train)->excludes(secure);
}

}  // namespace

void RegisterTrainCommands(CLI::App& app, Status* result) {
  auto f = std::make_shared<TrainFlags>();
  auto* train = app.add_subcommand(
      "train", "train a team policy: replay, learner, actors and eval as child processes over DDS "
               "(--inprocess: everything in this process)");
  std::string presets;
  for (const auto& n : core::PresetNames()) presets += (presets.empty() ? "" : " ") + n;
  train->add_option("--preset", f->preset, "environment preset: " + presets);
  train->add_option("--method", f->method, "mixture|ma_gail|nc_ma_gail|bc_dc|marl");
  train->add_option("--config", f->config, "TrainConfig text proto (flags override it)");
  train->add_option("--iterations", f->iterations, "iterations (BC epochs for bc_dc)");
  train->add_option("--envs", f->envs, "env copies per rollout (1 = the reference rollout)");
  train->add_option("--seed", f->seed, "seed");
  train->add_option("--out", f->out, "run directory");
  train->add_option("--resume", f->resume, "continue the run in this directory");
  train->add_option("--stop-after", f->stop_after, "stop (saving state) after N iterations");
  train->add_flag("--quiet", f->quiet, "no per-iteration progress lines");
  train->add_option("--threads", f->threads, "LibTorch compute threads")->capture_default_str();
  train->add_option("--blas-threads", f->blas_threads,
                    "OpenBLAS threads (0 = 1 beside update threads or for hidden < 128, else all; docs/config.md)")
      ->capture_default_str();
  train->add_option("--update-threads", f->update_threads,
                    "threads per PPO minibatch (0 = the config's update_threads, default 2)")
      ->capture_default_str();
  train->add_flag("--inprocess", f->inprocess, "single-process trainer (no DDS)");
  AddDistributedFlags(train, &f->dist);
  train->callback([train, f, result] { *result = RunTrain(*train, *f); });

  auto e = std::make_shared<EvalFlags>();
  auto* eval = app.add_subcommand("eval", "evaluate a checkpoint with the final protocol (§8.4)");
  eval->add_option("--checkpoint", e->checkpoint, "checkpoint directory (RUN/best)");
  eval->add_option("--episodes", e->episodes, "episodes per repeat")->capture_default_str();
  eval->add_option("--repeats", e->repeats, "repeats")->capture_default_str();
  eval->add_option("--seed", e->seed, "evaluation seed")->capture_default_str();
  eval->add_flag("--json", e->json, "print one JSON object");
  auto eval_role = AddEvalRoleFlags(eval);
  eval->callback([e, eval_role, result] {
    if (!eval_role(result)) *result = RunEval(*e);
  });
  RegisterRuntimeCommands(app, result);
}

}  // namespace mixture::tools
