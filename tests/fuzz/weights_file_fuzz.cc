// Fuzzes the policy weights-file reader (model/weights_file.h, ParseWeightsFile) with the input as
// the file's bytes, as it is and with the trailing CRC-32 recomputed (a forged file), so that the
// count, size and finiteness checks see every mutation.
#include <cstddef>
#include <cstdint>
#include <string>

#include "common/file_util.h"
#include "model/weights_file.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* bytes, size_t size) {
  std::string data(reinterpret_cast<const char*>(bytes), size);
  (void)mixture::model::ParseWeightsFile("fuzz.weights", data);
  if (data.size() >= 4) {
    const uint32_t crc = mixture::Crc32(data.data(), data.size() - 4);
    for (int b = 0; b < 4; ++b) data[data.size() - 4 + b] = static_cast<char>((crc >> (8 * b)) & 0xFF);
    auto w = mixture::model::ParseWeightsFile("fuzz.weights", data);
    if (w.ok() && w->values.size() != (data.size() - 28) / sizeof(float)) __builtin_trap();
  }
  return 0;
}
