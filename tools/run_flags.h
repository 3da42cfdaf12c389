// Flags shared by the commands that join a run over DDS (the roles, top, publish-demos).
#pragma once

#include <string>

#include <CLI/CLI.hpp>

#include "common/dds/runtime.h"
#include "common/status.h"
#include "core/trainer_config.h"

namespace mixture::tools {

struct RunFlags {
  std::string run_id;
  int domain = -1;
};

// --run-id (required unless `required` is false) and --domain.
void AddRunFlags(CLI::App* cmd, RunFlags* f, bool required = true);
// The run's address; errors name the flag.
StatusOr<dds::RunAddress> Address(const RunFlags& f);
// --threads [1, 1024], --blas-threads [0, 1024], --update-threads [0, 64] (0 = the config's;
// TrainConfig's own bound): the same check for `train` (--prepare too) and the learner role.
Status CheckThreadFlags(int threads, int blas_threads, int update_threads);
// --config FILE (a run's config.pbtxt), or --preset/--method with the reference defaults.
StatusOr<core::TrainerConfig> RoleConfig(const std::string& config, const std::string& preset,
                                         const std::string& method);

}  // namespace mixture::tools
