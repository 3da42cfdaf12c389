// Small file helpers: whole-file reads, atomic writes (temp file + fsync + rename), CRC-32.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "common/status.h"

namespace mixture {

// The whole file; NotFound when it cannot be opened, InvalidArgument for a directory.
StatusOr<std::string> ReadFile(const std::string& path);

// Writes `data` to `path` so that readers see either the old file or the complete new one:
// it writes `path.tmp.<pid>`, fsyncs it, renames it over `path` and fsyncs the directory.
Status WriteFileAtomically(const std::string& path, std::string_view data);

// Creates `path` and its parents if missing.
Status MakeDirs(const std::string& path);

// CRC-32 (IEEE 802.3 polynomial, as zlib's crc32).
uint32_t Crc32(const void* data, size_t size, uint32_t crc = 0);

}  // namespace mixture

namespace mixture {

// Makes directory `staged` (complete) appear at `path`, replacing what was there: the old one is
// renamed to `path.old` first and removed after. A crash leaves `path` or `path.old` complete;
// RecoverDirectory puts `path.old` back when `path` is missing.
Status ReplaceDirectory(const std::string& staged, const std::string& path);
void RecoverDirectory(const std::string& path);

}  // namespace mixture
