// The distributed roles as commands: `actor`, `replay`, `learner` and `eval --run-id` (the
// roles themselves live in actor/, replay/ and learner/; these only parse and check flags).
#include <memory>
#include <string>

#include "actor/actor.h"
#include "learner/learner_service.h"
#include "replay/service.h"
#include "tools/commands.h"
#include "tools/run_flags.h"

namespace mixture::tools {
namespace {

struct RoleFlags {
  RunFlags run;
  std::string config, preset, method, dir, demos;
  int id = 0, envs = 0, eval_repeats = 1, checkpoint_every = 1, threads = 1, blas_threads = 0, update_threads = 0;
  int64_t collect_steps = 512, steps_per_version = 0, capacity = 0, max_lag = 0, max_inserts = 0, max_chunks = 0;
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
  RETURN_IF_ERROR(JoinSecurely(f.run.secure_dir, "actor", o.run.run_id, o.run.domain));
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
  RETURN_IF_ERROR(JoinSecurely(f.run.secure_dir, "replay", o.run.run_id, o.run.domain));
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
  RETURN_IF_ERROR(CheckThreadFlags(f.threads, f.blas_threads, f.update_threads));
  o.checkpoint_every = f.checkpoint_every;
  o.max_policy_lag = f.max_lag;
  o.threads = f.threads;
  o.blas_threads = f.blas_threads;
  o.update_threads = f.update_threads;
  RETURN_IF_ERROR(JoinSecurely(f.run.secure_dir, "learner", o.run.run_id, o.run.domain));
  return learner::RunLearnerService(o);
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
  AddSecureFlag(eval, &ef->run.secure_dir, "eval", "role mode (--run-id) only");
  return [ef](Status* result) {
    if (ef->run.run_id.empty() && ef->run.secure_dir.empty()) return false;  // checkpoint mode
    *result = [&]() -> Status {
      if (ef->run.run_id.empty()) {
        return InvalidArgumentError("--secure is for the eval role: give --run-id ID --dir DIR");
      }
      actor::EvalServiceOptions o;
      ASSIGN_OR_RETURN(o.run, Address(ef->run));
      if (ef->dir.empty()) return InvalidArgumentError("eval --run-id needs --dir RUN_DIR");
      o.dir = ef->dir;
      if (ef->eval_repeats < 1) return InvalidArgumentError("--eval-repeats must be >= 1");
      o.repeats = ef->eval_repeats;
      ASSIGN_OR_RETURN(o.config, RoleConfig(ef->config.empty() ? ef->dir + "/config.pbtxt" : ef->config, "", ""));
      RETURN_IF_ERROR(JoinSecurely(ef->run.secure_dir, "eval", o.run.run_id, o.run.domain));
      return actor::RunEvalService(o);
    }();
    return true;
  };
}

void RegisterRoleCommands(CLI::App& app, Status* result) {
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
  AddSecureFlag(actor, &af->run.secure_dir, "actor");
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
  AddSecureFlag(replay, &rf->run.secure_dir, "replay");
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
  AddSecureFlag(learner, &lf->run.secure_dir, "learner");
  learner->callback([lf, result] { *result = RunLearnerRole(*lf); });

}

void RegisterRuntimeCommands(CLI::App& app, Status* result) {
  RegisterRoleCommands(app, result);
  RegisterTopCommand(app, result);
  RegisterPlotCommand(app, result);
  RegisterPublishDemosCommand(app, result);
}

}  // namespace mixture::tools
