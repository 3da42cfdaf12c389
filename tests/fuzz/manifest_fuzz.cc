// Fuzzes what a resume reads before LibTorch sees a byte (learner/run_start.cc): the checkpoint
// manifest (text proto proto.CheckpointManifest, common/text_proto.h), the config recorded in it
// (core::CheckpointTrainerConfig: resolved and validated), and the size / CRC-32 check of a state
// file against the manifest's entries (learner/state_check.h). The input is the manifest's text,
// then optionally a NUL byte and the bytes of one state file, checked as each name the manifest
// lists. LibTorch's own archive parser is not fuzzed here (docs/security.md, "Fuzzing").
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "checkpoint.pb.h"
#include "common/text_proto.h"
#include "core/trainer_config.h"
#include "learner/state_check.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* bytes, size_t size) {
  const std::string input(reinterpret_cast<const char*>(bytes), size);
  const size_t nul = input.find('\0');
  const std::string text = input.substr(0, nul);
  const std::string file = nul == std::string::npos ? "" : input.substr(nul + 1);
  mixture::proto::CheckpointManifest manifest;
  if (!mixture::ParseTextProto(text, "state/manifest.pbtxt", &manifest).ok()) return 0;
  (void)mixture::core::CheckpointTrainerConfig(manifest.config(), "state/manifest.pbtxt");
  std::vector<mixture::learner::StateFile> expected;
  for (const auto& f : manifest.files()) expected.push_back({f.name(), f.size(), f.crc32()});
  for (const auto& f : manifest.files()) {
    (void)mixture::learner::CheckStateFileBytes("state/" + f.name(), f.name(), file, &expected);
  }
  (void)mixture::learner::CheckStateFileBytes("state/policy.pt", "policy.pt", file, &expected);
  return 0;
}
