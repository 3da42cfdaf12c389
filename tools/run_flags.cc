#include "tools/run_flags.h"

#include "common/dds/profile.h"
#include "common/security.h"
#include "config.pb.h"
#include "run/trainer.h"

namespace mixture::tools {

void AddRunFlags(CLI::App* cmd, RunFlags* f, bool required) {
  auto* o = cmd->add_option("--run-id", f->run_id, "run id (the DDS partition of the run)");
  if (required) o->required();
  cmd->add_option("--domain", f->domain, "DDS domain id (-1 = the configured default)")
      ->capture_default_str();
}

StatusOr<dds::RunAddress> Address(const RunFlags& f) {
  RETURN_IF_ERROR(dds::ValidateRunId(f.run_id));
  RETURN_IF_ERROR(dds::CheckDomain(f.domain));
  return dds::RunAddress{f.run_id, f.domain};
}

void AddSecureFlag(CLI::App* cmd, std::string* secure_dir, const std::string& role,
                   const std::string& scope) {
  auto* secure = cmd->add_option("--secure", *secure_dir,
                                 "DDS Security: join with the " + role + " identity in DIR (made by "
                                 "deploy/secure-run.sh; docs/security.md)" + (scope.empty() ? "" : "; " + scope))
                     ->type_name("DIR");
  AddInsecureFlag(cmd)->excludes(secure);
}

CLI::Option* AddInsecureFlag(CLI::App* cmd) {
  return cmd->add_flag_callback("--insecure", [] { dds::AllowInsecureProfile(); },
                                "join a DDS profile that is not loopback-only without DDS Security "
                                "(anyone on that network can read and steer the run; docs/security.md)");
}

Status JoinSecurely(const std::string& secure_dir, const std::string& role,
                    const std::string& run_id, int domain) {
  if (secure_dir.empty()) return Status::Ok();
  Status st = security::UseRoleIdentity(secure_dir, role, run_id, domain);
  if (!st.ok()) return Status(st.code(), "--secure: " + st.message());
  return st;
}

Status CheckThreadFlags(int threads, int blas_threads, int update_threads) {
  if (threads < 1 || threads > 1024) return InvalidArgumentError("--threads must be in [1, 1024]");
  if (blas_threads < 0 || blas_threads > 1024) {
    return InvalidArgumentError("--blas-threads must be in [0, 1024]");
  }
  if (update_threads < 0 || update_threads > 64) {
    return InvalidArgumentError("--update-threads must be in [0, 64]");
  }
  return Status::Ok();
}

StatusOr<core::TrainerConfig> RoleConfig(const std::string& config, const std::string& preset,
                                            const std::string& method) {
  if (!config.empty()) {
    auto c = run::LoadRunConfig(config);
    if (!c.ok()) return Status(c.status().code(), config + ": " + c.status().message());
    return c;
  }
  if (preset.empty() || method.empty()) {
    return InvalidArgumentError("give --config FILE (a run's config.pbtxt) or --preset and --method");
  }
  proto::TrainConfig file;
  ASSIGN_OR_RETURN(auto c, core::ResolveTrainerConfig(file, preset, method));
  RETURN_IF_ERROR(core::ValidateTrainerConfig(c));
  return c;
}

}  // namespace mixture::tools
