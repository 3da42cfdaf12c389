// DDS Security of a run (docs/security.md): which Cyclone DDS configuration a role's process
// gets, and the check that a deploy/secure-run.sh directory holds what the roles need.
// Plain functions, no state; thread-safe.
#pragma once

#include <string>
#include <vector>

#include "common/status.h"

namespace mixture::security {

// The CYCLONEDDS_URI of a process that runs `role` (learner, actor, replay, eval, orchestrator,
// observer, demos, watch or all) with the identity in `secure_dir`: `base_uri` (for example
// "file:///.../deploy/cyclonedds.xml"; empty: none) followed by "file://<secure_dir>/<role>.xml",
// with `secure_dir` made absolute. Cyclone DDS reads the comma-separated list in order, so the
// role's <Security> section is added to the base profile. Precondition: CheckSecureDir passed.
std::string SecureRoleUri(const std::string& base_uri, const std::string& secure_dir,
                          const std::string& role);

// OK when `secure_dir` holds ca.pem and governance.p7s and, for every role in `roles`,
// <role>.pem, <role>.key, permissions-<role>.p7s and <role>.xml. Otherwise NotFound naming the
// first missing file, FailedPrecondition when a <role>.key is readable by group or others, or
// InvalidArgument when the path cannot go into CYCLONEDDS_URI (a comma) or `roles` is empty.
// ca.key is not needed (and should not be on a host that only runs roles).
Status CheckSecureDir(const std::string& secure_dir, const std::vector<std::string>& roles);

// OK when secure_dir/run.txt (deploy/secure-run.sh) grants the partition of `run_id`
// ("mixture.<run id>", or "mixture.*") and, for domain >= 0, that domain; otherwise an error
// naming the file and what differs.
Status CheckSecureRun(const std::string& secure_dir, const std::string& run_id, int domain);

// Makes this process join as `role` with the identity in `secure_dir`: CheckSecureDir for that
// role, CheckSecureRun for `run_id` (not checked when empty) and `domain`, then sets
// CYCLONEDDS_URI to SecureRoleUri(the inherited CYCLONEDDS_URI, secure_dir, role). Child
// processes started afterwards inherit it. Call before this process creates its first DDS
// participant (Cyclone reads the variable then). Not thread-safe (setenv).
Status UseRoleIdentity(const std::string& secure_dir, const std::string& role,
                       const std::string& run_id, int domain);

}  // namespace mixture::security
