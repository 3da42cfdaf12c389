#include "common/logging.h"

#include <cstdio>
#include <cstdlib>

#include <spdlog/sinks/stdout_color_sinks.h>

namespace mixture {

void InitLogging() {
  static bool done = false;
  if (done) return;
  done = true;
  auto logger = spdlog::stderr_color_mt("mixture");
  logger->set_pattern("%^[%Y-%m-%d %H:%M:%S.%e %L]%$ %v");
  spdlog::set_default_logger(logger);
}

Status SetLogLevel(const std::string& level) {
  InitLogging();
  auto parsed = spdlog::level::from_str(level);
  if (parsed == spdlog::level::off && level != "off") {
    return InvalidArgumentError("--log-level: unknown level '" + level +
                                "' (trace|debug|info|warn|error|off)");
  }
  spdlog::set_level(parsed);
  return Status::Ok();
}

void CheckFailed(const char* file, int line, const char* expr) {
  std::fprintf(stderr, "CHECK failed at %s:%d: %s\n", file, line, expr);
  std::fflush(stderr);
  std::abort();
}

}  // namespace mixture
