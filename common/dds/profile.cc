#include "common/dds/profile.h"

#include <atomic>
#include <cstdlib>
#include <regex>
#include <vector>

#include "common/file_util.h"

namespace mixture::dds {
namespace {

std::atomic<bool> g_insecure{false};

std::vector<std::string> SplitUri(const std::string& uri) {
  std::vector<std::string> parts;
  size_t at = 0;
  while (at <= uri.size()) {
    const size_t comma = uri.find(',', at);
    std::string part = uri.substr(at, comma == std::string::npos ? std::string::npos : comma - at);
    while (!part.empty() && std::isspace(static_cast<unsigned char>(part.front()))) part.erase(part.begin());
    if (!part.empty()) parts.push_back(part);
    if (comma == std::string::npos) break;
    at = comma + 1;
  }
  return parts;
}

// ${VAR} and $VAR-less text: Cyclone expands ${VAR} (and ${VAR:-default}) from the environment.
std::string Expand(const std::string& text) {
  static const std::regex var(R"(\$\{([A-Za-z_][A-Za-z0-9_]*)(:-([^}]*))?\})");
  std::string out;
  auto begin = std::sregex_iterator(text.begin(), text.end(), var);
  size_t last = 0;
  for (auto it = begin; it != std::sregex_iterator(); ++it) {
    out += text.substr(last, it->position() - last);
    const char* value = std::getenv((*it)[1].str().c_str());
    out += value && *value ? value : (*it)[3].str();
    last = it->position() + it->length();
  }
  return out + text.substr(last);
}

bool IsLoopbackName(const std::string& v) {
  return v == "lo" || v == "localhost" || v == "::1" || v.rfind("127.", 0) == 0 || v.rfind("lo:", 0) == 0;
}

}  // namespace

ProfileFacts InspectProfile(const std::string& uri) {
  ProfileFacts f;
  bool readable = true, any = false, all_loopback = true;
  static const std::regex iface(R"(<NetworkInterface\b([^>]*)>)");
  static const std::regex attr(R"re(\b(name|address)\s*=\s*"([^"]*)")re");
  static const std::regex old_style(R"(<NetworkInterfaceAddress>\s*([^<\s]*)\s*<)");
  for (const std::string& part : SplitUri(uri)) {
    std::string text = part;
    if (part.rfind("file://", 0) == 0) {
      auto read = ReadFile(part.substr(7));
      if (!read.ok()) {
        readable = false;
        continue;
      }
      text = *read;
    } else if (part.find('<') == std::string::npos) {  // a bare path, as Cyclone also takes
      auto read = ReadFile(part);
      if (!read.ok()) {
        readable = false;
        continue;
      }
      text = *read;
    }
    text = Expand(text);
    if (text.find("<Security>") != std::string::npos || text.find("<Security ") != std::string::npos) {
      f.secured = true;
    }
    for (auto it = std::sregex_iterator(text.begin(), text.end(), iface); it != std::sregex_iterator(); ++it) {
      const std::string attrs = (*it)[1].str();
      for (auto a = std::sregex_iterator(attrs.begin(), attrs.end(), attr); a != std::sregex_iterator(); ++a) {
        const std::string value = (*a)[2].str();
        any = true;
        all_loopback = all_loopback && IsLoopbackName(value);
        f.interfaces += (f.interfaces.empty() ? "" : ",") + value;
      }
    }
    for (auto it = std::sregex_iterator(text.begin(), text.end(), old_style); it != std::sregex_iterator(); ++it) {
      any = true;
      all_loopback = all_loopback && IsLoopbackName((*it)[1].str());
      f.interfaces += (f.interfaces.empty() ? "" : ",") + (*it)[1].str();
    }
  }
  f.loopback_only = readable && any && all_loopback;
  return f;
}

void AllowInsecureProfile() {
  g_insecure.store(true);
  setenv("MIXTURE_DDS_INSECURE", "1", 1);  // the children of `train` inherit it
}

Status CheckProfile() {
  const char* env = std::getenv("CYCLONEDDS_URI");
  if (!env || !*env) {  // Cyclone's default is every interface: use the loopback profile instead
    setenv("CYCLONEDDS_URI", kLoopbackProfileXml, 1);
    env = std::getenv("CYCLONEDDS_URI");
  }
  const std::string uri = env ? env : "";
  const char* insecure = std::getenv("MIXTURE_DDS_INSECURE");
  if (g_insecure.load() || (insecure && std::string(insecure) == "1")) return Status::Ok();
  const ProfileFacts f = InspectProfile(uri);
  if (f.loopback_only || f.secured) return Status::Ok();
  const std::string what = "the DDS profile (CYCLONEDDS_URI) is not loopback-only (interfaces: " +
                           (f.interfaces.empty() ? std::string("none named") : f.interfaces) + ")";
  return FailedPreconditionError(what + " and not secured: give --secure DIR (deploy/secure-run.sh), "
                                        "or --insecure to let anyone on that network read and steer the run, "
                                        "or use deploy/cyclonedds.xml (docs/security.md)");
}

}  // namespace mixture::dds
