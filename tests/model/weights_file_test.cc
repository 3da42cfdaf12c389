// Weights files found by the fuzz target tests/fuzz/weights_file_fuzz.cc (docs/security.md,
// "Fuzzing"): inputs that once reached undefined behaviour, kept as regression tests.
#include "model/weights_file.h"

#include <cstring>
#include <string>

#include <gtest/gtest.h>

#include "common/file_util.h"

namespace mixture::model {
namespace {

// A weights file of `count` (declared) and `values` (present), with a valid CRC-32.
std::string File(uint64_t count, const std::string& values) {
  std::string data = "MXWGHT01";
  const uint64_t hash = 0x1234abcd;
  data.append(reinterpret_cast<const char*>(&hash), 8);
  data.append(reinterpret_cast<const char*>(&count), 8);
  data += values;
  const uint32_t crc = Crc32(data.data(), data.size());
  data.append(reinterpret_cast<const char*>(&crc), 4);
  return data;
}

// Found by the fuzzer: a file of zero weights copied 0 bytes from a null vector buffer (UBSan:
// null pointer passed to memcpy). It is a well-formed file and reads as no weights.
TEST(WeightsFileFuzzFindings, ZeroWeightsReadAsAnEmptyVector) {
  auto w = ParseWeightsFile("zero.weights", File(0, ""));
  ASSERT_TRUE(w.ok()) << w.status().message();
  EXPECT_TRUE(w->values.empty());
  EXPECT_EQ(w->layout_hash, 0x1234abcdu);
}

TEST(WeightsFileFuzzFindings, CountsThatDoNotMatchTheBytesAreOneLineNamingTheFile) {
  for (uint64_t count : {uint64_t{2}, uint64_t{1} << 62, ~uint64_t{0}}) {
    auto w = ParseWeightsFile("x.weights", File(count, std::string(4, '\0')));
    ASSERT_FALSE(w.ok()) << count;
    EXPECT_EQ(w.status().code(), StatusCode::kDataLoss);
    EXPECT_NE(w.status().message().find("x.weights: truncated"), std::string::npos)
        << w.status().message();
  }
}

}  // namespace
}  // namespace mixture::model
