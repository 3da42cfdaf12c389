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
// Inside a BatchedSync on the same thread it does not fsync (the batch's Commit does).
Status WriteFileAtomically(const std::string& path, std::string_view data);

// Makes many files durable at once: while one is alive, WriteFileAtomically on this thread
// writes and renames without its two fsyncs per file, and Commit() flushes everything written
// so far with one syncfs(2) of the file system holding `dir` (one device flush for a whole
// checkpoint instead of two per file; the checkpoint's files are still complete or absent
// after a process crash, and durable after Commit). Not nestable; not copyable.
class BatchedSync {
 public:
  explicit BatchedSync(std::string dir);
  ~BatchedSync();
  BatchedSync(const BatchedSync&) = delete;
  BatchedSync& operator=(const BatchedSync&) = delete;
  // Ends the batch: syncs the file system of `dir`; an error names `dir`.
  Status Commit();

 private:
  std::string dir_;
  bool open_ = true;
};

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
