// Subcommands of the `mixture` CLI. Each Register* function adds one subcommand (with its own
// --help) to `app`; when the subcommand runs, its outcome is stored in `*result` and main prints
// a non-OK status as one line and exits non-zero.
#pragma once

#include <functional>

#include <CLI/CLI.hpp>

#include "common/status.h"
#include "run/trainer.h"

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
// actor, replay, learner, top, plot, publish-demos.
void RegisterRuntimeCommands(CLI::App& app, Status* result);
void RegisterRoleCommands(CLI::App& app, Status* result);
void RegisterTopCommand(CLI::App& app, Status* result);
void RegisterPlotCommand(CLI::App& app, Status* result);
void RegisterPublishDemosCommand(CLI::App& app, Status* result);
// results (docs/results.md's tables and curves from run directories).
void RegisterResultsCommand(CLI::App& app, Status* result);
// Adds the role-mode flags (--run-id, --dir, ...) to `eval`; the returned function runs the
// eval role and returns true when --run-id was given.
std::function<bool(Status*)> AddEvalRoleFlags(CLI::App* eval);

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
