#include "model/weights_file.h"

#include <cmath>
#include <cstring>

#include "common/file_util.h"

namespace mixture::model {
namespace {
constexpr char kMagic[9] = "MXWGHT01";

template <typename T>
void Put(std::string& out, T v) {
  out.append(reinterpret_cast<const char*>(&v), sizeof(T));
}
}  // namespace

Status WriteWeightsFile(const std::string& path, const core::FlatWeights& w) {
  std::string out(kMagic, 8);
  Put<uint64_t>(out, w.layout_hash);
  Put<uint64_t>(out, w.values.size());
  out.append(reinterpret_cast<const char*>(w.values.data()), sizeof(float) * w.values.size());
  Put<uint32_t>(out, Crc32(out.data(), out.size()));
  return WriteFileAtomically(path, out);
}

StatusOr<core::FlatWeights> ReadWeightsFile(const std::string& path) {
  ASSIGN_OR_RETURN(const std::string data, ReadFile(path));
  return ParseWeightsFile(path, data);
}

StatusOr<core::FlatWeights> ParseWeightsFile(const std::string& path, std::string_view data) {
  if (data.size() < 28 || std::memcmp(data.data(), kMagic, 8) != 0) {
    return DataLossError(path + ": not a mixture weights file (bad magic or too short)");
  }
  core::FlatWeights w;
  uint64_t count = 0;
  std::memcpy(&w.layout_hash, data.data() + 8, 8);
  std::memcpy(&count, data.data() + 16, 8);
  // Compare the count with the bytes there are before multiplying: a huge count must not wrap.
  if (count > (data.size() - 28) / sizeof(float) || data.size() != 28 + count * sizeof(float)) {
    return DataLossError(path + ": truncated: " + std::to_string(data.size()) + " bytes for " +
                         std::to_string(count) + " weights");
  }
  uint32_t crc = 0;
  std::memcpy(&crc, data.data() + data.size() - 4, 4);
  if (Crc32(data.data(), data.size() - 4) != crc) return DataLossError(path + ": CRC mismatch");
  w.values.resize(count);
  if (count > 0) std::memcpy(w.values.data(), data.data() + 24, count * sizeof(float));
  for (size_t k = 0; k < w.values.size(); ++k) {
    if (!std::isfinite(w.values[k])) {
      return DataLossError(path + ": weight " + std::to_string(k) + " is not finite (" +
                           std::to_string(w.values[k]) + ")");
    }
  }
  return w;
}

}  // namespace mixture::model
