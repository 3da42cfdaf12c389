// Flags shared by the commands that join a run over DDS (the roles, top, publish-demos; --secure
// also record, watch and the DDS benchmarks).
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
  std::string secure_dir;  // --secure (AddSecureFlag); empty: no DDS Security
};

// --run-id (required unless `required` is false) and --domain.
void AddRunFlags(CLI::App* cmd, RunFlags* f, bool required = true);
// The run's address; errors name the flag.
StatusOr<dds::RunAddress> Address(const RunFlags& f);
// --secure DIR: the command joins with `role`'s DDS Security identity from DIR
// (deploy/secure-run.sh; docs/security.md). `scope` ends the help text (e.g. "--run-id only").
void AddSecureFlag(CLI::App* cmd, std::string* secure_dir, const std::string& role,
                   const std::string& scope = "");
// --insecure: dds::AllowInsecureProfile (AddSecureFlag adds it, excluding --secure).
CLI::Option* AddInsecureFlag(CLI::App* cmd);
// With a --secure DIR: security::UseRoleIdentity (DIR holds `role`'s identity and grants
// `run_id` (empty: not checked) on `domain`; this process's CYCLONEDDS_URI gets DIR/<role>.xml).
// Call after the flags are checked, before the first DDS participant. Without: nothing.
// Errors are one line naming the missing or mismatching file.
Status JoinSecurely(const std::string& secure_dir, const std::string& role,
                    const std::string& run_id, int domain);
// --threads [1, 1024], --blas-threads [0, 1024], --update-threads [0, 64] (0 = the config's;
// TrainConfig's own bound): the same check for `train` (--prepare too) and the learner role.
Status CheckThreadFlags(int threads, int blas_threads, int update_threads);
// --config FILE (a run's config.pbtxt), or --preset/--method with the reference defaults.
StatusOr<core::TrainerConfig> RoleConfig(const std::string& config, const std::string& preset,
                                         const std::string& method);

}  // namespace mixture::tools
