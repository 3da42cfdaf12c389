#include "common/security.h"

#include <sys/stat.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

namespace mixture::security {
namespace {

std::string AbsoluteDir(const std::string& dir) {
  std::error_code ec;
  std::filesystem::path p = std::filesystem::absolute(dir, ec);
  if (ec) p = dir;
  std::string s = p.lexically_normal().string();
  while (s.size() > 1 && s.back() == '/') s.pop_back();
  return s;
}

Status CheckFile(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0 || !S_ISREG(st.st_mode)) {
    return NotFoundError(path + ": missing (create it with deploy/secure-run.sh)");
  }
  return Status::Ok();
}

Status CheckPrivateKey(const std::string& path) {
  RETURN_IF_ERROR(CheckFile(path));
  struct stat st {};
  ::stat(path.c_str(), &st);
  if ((st.st_mode & (S_IRWXG | S_IRWXO)) != 0) {
    return FailedPreconditionError(path + ": private key readable by group or others (chmod 600 it)");
  }
  return Status::Ok();
}

}  // namespace

std::string SecureRoleUri(const std::string& base_uri, const std::string& secure_dir,
                          const std::string& role) {
  const std::string fragment = "file://" + AbsoluteDir(secure_dir) + "/" + role + ".xml";
  return base_uri.empty() ? fragment : base_uri + "," + fragment;
}

Status CheckSecureDir(const std::string& secure_dir, const std::vector<std::string>& roles) {
  if (roles.empty()) return InvalidArgumentError("no roles to check in " + secure_dir);
  const std::string dir = AbsoluteDir(secure_dir);
  if (dir.find(',') != std::string::npos) {
    return InvalidArgumentError(dir + ": a security directory may not contain ',' (CYCLONEDDS_URI separator)");
  }
  if (!std::filesystem::is_directory(dir)) {
    return NotFoundError(dir + ": no such security directory (create it with deploy/secure-run.sh)");
  }
  RETURN_IF_ERROR(CheckFile(dir + "/ca.pem"));
  RETURN_IF_ERROR(CheckFile(dir + "/governance.p7s"));
  for (const std::string& role : roles) {
    RETURN_IF_ERROR(CheckFile(dir + "/" + role + ".pem"));
    RETURN_IF_ERROR(CheckPrivateKey(dir + "/" + role + ".key"));
    RETURN_IF_ERROR(CheckFile(dir + "/permissions-" + role + ".p7s"));
    RETURN_IF_ERROR(CheckFile(dir + "/" + role + ".xml"));
  }
  return Status::Ok();
}

Status CheckSecureRun(const std::string& secure_dir, const std::string& run_id, int domain) {
  const std::string path = AbsoluteDir(secure_dir) + "/run.txt";
  std::ifstream in(path);
  if (!in) return NotFoundError(path + ": missing (written by deploy/secure-run.sh)");
  std::map<std::string, std::string> fields;
  for (std::string line; std::getline(in, line);) {
    std::istringstream words(line);
    std::string key, value;
    if (words >> key >> value) fields[key] = value;
  }
  const std::string partition = "mixture." + run_id;
  if (fields["partition"] != partition && fields["partition"] != "mixture.*") {
    return FailedPreconditionError(path + ": the permissions are for partition '" + fields["partition"] +
                                   "', this run is " + partition + " (deploy/secure-run.sh DIR --run-id " +
                                   run_id + ")");
  }
  if (domain >= 0 && fields["domain"] != std::to_string(domain)) {
    return FailedPreconditionError(path + ": the permissions are for DDS domain " + fields["domain"] +
                                   ", this run uses " + std::to_string(domain));
  }
  return Status::Ok();
}

Status UseRoleIdentity(const std::string& secure_dir, const std::string& role,
                       const std::string& run_id, int domain) {
  RETURN_IF_ERROR(CheckSecureDir(secure_dir, {role}));
  if (!run_id.empty()) RETURN_IF_ERROR(CheckSecureRun(secure_dir, run_id, domain));
  const char* inherited = std::getenv("CYCLONEDDS_URI");
  const std::string uri = SecureRoleUri(inherited ? inherited : "", secure_dir, role);
  if (::setenv("CYCLONEDDS_URI", uri.c_str(), 1) != 0) {
    return InternalError("cannot set CYCLONEDDS_URI for the " + role + " identity");
  }
  return Status::Ok();
}

}  // namespace mixture::security
