#include "learner/state_check.h"

#include <algorithm>
#include <cinttypes>
#include <cstdio>

#include "common/file_util.h"

namespace mixture::learner {
namespace {

std::string Hex(uint32_t v) {
  char buf[16];
  std::snprintf(buf, sizeof(buf), "%08" PRIx32, v);
  return buf;
}

}  // namespace

Status CheckStateFileBytes(const std::string& path, const std::string& name,
                           std::string_view bytes, const std::vector<StateFile>* expected) {
  if (expected == nullptr || expected->empty()) return Status::Ok();
  const auto it = std::find_if(expected->begin(), expected->end(),
                               [&](const StateFile& f) { return f.name == name; });
  if (it == expected->end()) {
    return DataLossError(path + ": not among the files the checkpoint's manifest records");
  }
  if (bytes.size() != it->size) {
    return DataLossError(path + ": " + std::to_string(bytes.size()) +
                         " bytes, the manifest records " + std::to_string(it->size) +
                         " (truncated or replaced)");
  }
  const uint32_t crc = Crc32(bytes.data(), bytes.size());
  if (crc != it->crc32) {
    return DataLossError(path + ": CRC-32 " + Hex(crc) + " differs from the manifest's " +
                         Hex(it->crc32) + " (the file is corrupt)");
  }
  return Status::Ok();
}

}  // namespace mixture::learner
