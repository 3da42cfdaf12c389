// Subcommands of the `mixture` CLI. Each Register* function adds one subcommand (with its own
// --help) to `app`; when the subcommand runs, its outcome is stored in `*result` and main prints
// a non-OK status as one line and exits non-zero.
#pragma once

#include <CLI/CLI.hpp>

#include "common/status.h"

namespace mixture::tools {

void RegisterEnvsCommand(CLI::App& app, Status* result);
void RegisterDemosCommand(CLI::App& app, Status* result);
void RegisterBenchCommand(CLI::App& app, Status* result);
void RegisterTrainCommands(CLI::App& app, Status* result);
// `bench learner`, added under the `bench` subcommand.
void RegisterLearnerBench(CLI::App* bench, Status* result);

// Adds the --env/--n-fires options shared by several subcommands.
struct EnvFlags {
  std::string preset;
  int n_fires = 0;
  int max_steps = 0;
};
void AddEnvFlags(CLI::App* cmd, EnvFlags* flags, bool required = true);

}  // namespace mixture::tools
