// Fuzzes the demonstration-file reader (envs/demos/demo_io.h, ParseDemoFile) with the input as
// the file's bytes, twice: as it is (a corrupt file: the CRC must refuse it), and with every
// record's CRC-32 recomputed so that the mutations reach the protobuf parse and the validation of
// the header and episodes (a forged file). A valid file is also checked against its preset's spec.
#include <cstddef>
#include <cstdint>
#include <string>

#include "common/file_util.h"
#include "core/env_spec.h"
#include "envs/demos/demo_io.h"

namespace {

// Rewrites the CRC of each record (varint length, payload, fixed32 CRC) after the preamble,
// up to the first record that does not fit.
std::string WithValidCrcs(std::string data) {
  size_t pos = mixture::envs::kDemoMagicSize + 4;
  while (pos < data.size()) {
    uint64_t length = 0;
    int shift = 0;
    while (pos < data.size() && shift < 64) {
      const uint8_t byte = static_cast<uint8_t>(data[pos++]);
      length |= uint64_t{byte & 0x7Fu} << shift;
      shift += 7;
      if ((byte & 0x80) == 0) break;
    }
    if (length > data.size() || pos + length + 4 > data.size()) break;
    const uint32_t crc = mixture::Crc32(data.data() + pos, length);
    for (int b = 0; b < 4; ++b) data[pos + length + b] = static_cast<char>((crc >> (8 * b)) & 0xFF);
    pos += length + 4;
  }
  return data;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* bytes, size_t size) {
  const std::string data(reinterpret_cast<const char*>(bytes), size);
  (void)mixture::envs::ParseDemoFile("fuzz.demo", data);
  const std::string forged = WithValidCrcs(data);
  auto demos = mixture::envs::ParseDemoFile("fuzz.demo", forged);
  if (demos.ok()) {
    auto spec = mixture::core::MakeEnvSpec(demos->header.preset());
    if (spec.ok()) (void)mixture::envs::ParseDemoFile("fuzz.demo", forged, spec->get());
  }
  return 0;
}
