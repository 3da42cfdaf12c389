// The one logging header: spdlog behind a few macros, plus CHECK for broken invariants.
// Thread-safe (spdlog's default logger is synchronised).
#pragma once

#include <string>

#include <spdlog/spdlog.h>

#include "common/status.h"

namespace mixture {

// Sets the global level from "trace|debug|info|warn|error|off". Logs go to stderr.
Status SetLogLevel(const std::string& level);
void InitLogging();

[[noreturn]] void CheckFailed(const char* file, int line, const char* expr);

}  // namespace mixture

#define LOG_DEBUG(...) SPDLOG_DEBUG(__VA_ARGS__)
#define LOG_INFO(...) ::spdlog::info(__VA_ARGS__)
#define LOG_WARN(...) ::spdlog::warn(__VA_ARGS__)
#define LOG_ERROR(...) ::spdlog::error(__VA_ARGS__)

// Logs and aborts when an invariant does not hold (never for bad input: use Status).
#define MIXTURE_CHECK(cond) \
  do {                      \
    if (!(cond)) ::mixture::CheckFailed(__FILE__, __LINE__, #cond); \
  } while (0)
