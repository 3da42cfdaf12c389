// Policy weight files: magic "MXWGHT01", fixed64 layout hash, fixed64 count, count float32
// values, fixed32 CRC-32 of everything before it. Written atomically; reading checks the
// magic, the size (before allocating), the CRC and that every value is finite, and names the
// file in every error.
#pragma once

#include <string>
#include <string_view>

#include "common/status.h"
#include "core/flat_weights.h"

namespace mixture::model {

Status WriteWeightsFile(const std::string& path, const core::FlatWeights& weights);
StatusOr<core::FlatWeights> ReadWeightsFile(const std::string& path);
// The same for a file's bytes in memory (`path` names it in errors; tests/fuzz calls it).
StatusOr<core::FlatWeights> ParseWeightsFile(const std::string& path, std::string_view data);

}  // namespace mixture::model
