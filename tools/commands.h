// Subcommands of the `mixture` CLI. Each Register* function adds one subcommand (with its own
// --help) to `app`; when the subcommand runs, its outcome is stored in `*result` and main prints
// a non-OK status as one line and exits non-zero.
#pragma once

#include <functional>

#include <CLI/CLI.hpp>

#include "common/status.h"
#include "learner/trainer.h"

namespace mixture::tools {

void RegisterEnvsCommand(CLI::App& app, Status* result);
void RegisterDemosCommand(CLI::App& app, Status* result);
void RegisterBenchCommand(CLI::App& app, Status* result);
void RegisterTrainCommands(CLI::App& app, Status* result);
// record (the demonstration page).
void RegisterRecordCommand(CLI::App& app, Status* result);
// study serve / study report (the user study).
void RegisterStudyCommands(CLI::App& app, Status* result);
void RegisterStudyReportCommand(CLI::App* study, Status* result);
// watch (the page in viewing mode).
void RegisterWatchCommand(CLI::App& app, Status* result);
// actor, replay, learner, top, plot.
void RegisterRuntimeCommands(CLI::App& app, Status* result);
// Adds the role-mode flags (--run-id, --dir, ...) to `eval`; the returned function runs the
// eval role and returns true when --run-id was given.
std::function<bool(Status*)> AddEvalRoleFlags(CLI::App* eval);

// `train` without --inprocess: replay, learner, K actors and eval as child processes.
struct DistributedFlags {
  int actors = 2, envs_per_actor = 0, domain = -1;
  int64_t max_policy_lag = 1;
  int eval_repeats = 1;       // the eval role's repeats per evaluation
  bool prepare_only = false;  // write config.pbtxt, demos and run_id, start nothing
  std::string run_id;
};
Status RunDistributedTrain(learner::TrainOptions options, const DistributedFlags& flags);

// `bench learner` and `bench gemm`, added under the `bench` subcommand.
void RegisterLearnerBench(CLI::App* bench, Status* result);
// `bench ingest` and `bench weights` (DDS).
void RegisterDdsBench(CLI::App* bench, Status* result);

// Adds the --env/--n-fires options shared by several subcommands.
struct EnvFlags {
  std::string preset;
  int n_fires = 0;
  int max_steps = 0;
};
void AddEnvFlags(CLI::App* cmd, EnvFlags* flags, bool required = true);

}  // namespace mixture::tools
