// The check every state file of a checkpoint passes before LibTorch parses it
// (learner/state_files.cc): its name listed in the manifest, its size and CRC-32 the manifest's.
// No LibTorch here, so that tests/fuzz can run it. Stateless, thread-safe.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "common/status.h"
#include "learner/learner.h"

namespace mixture::learner {

// OK when `expected` is null or empty (a manifest before format 2) or lists `name` with the size
// and CRC-32 of `bytes`; otherwise DataLoss naming `path` and what differs.
Status CheckStateFileBytes(const std::string& path, const std::string& name,
                           std::string_view bytes, const std::vector<StateFile>* expected);

}  // namespace mixture::learner
