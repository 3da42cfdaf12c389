#include "tests/fuzz/http_requests.h"

#include <unistd.h>

#include <filesystem>

namespace mixture::fuzz {

std::string ScratchDir(const std::string& name) {
  const char* base = std::filesystem::is_directory("/dev/shm") ? "/dev/shm" : "/tmp";
  const std::string dir = std::string(base) + "/mixture-fuzz-" + name + "-" + std::to_string(getpid());
  std::filesystem::create_directories(dir);
  return dir;
}

}  // namespace mixture::fuzz
