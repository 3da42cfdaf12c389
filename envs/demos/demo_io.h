// Demonstration files (design §5, format in common/proto/demo.proto): an 8-byte magic, a fixed32
// format version, then CRC-checked length-delimited records — a DemoHeader and num_episodes
// DemoEpisode messages. Reading checks everything a consumer relies on (a known preset and its
// layout, counts, shapes, action and message ranges, observations finite and in the env's range)
// so that a truncated, corrupt or forged file is one clear error naming the file and the
// episode / byte offset, never a partial read. Functions are thread-safe.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "common/status.h"
#include "demo.pb.h"
#include "core/env_spec.h"

namespace mixture::envs {

inline constexpr char kDemoMagic[] = "MXDEMO\r\n";  // 8 bytes on disk (no terminator)
inline constexpr int kDemoMagicSize = 8;
inline constexpr uint32_t kDemoFormatVersion = 1;

// A whole demonstration file in memory.
struct Demonstrations {
  proto::DemoHeader header;
  std::vector<proto::DemoEpisode> episodes;
};

// A header describing `spec` (preset, classes, map, vision, cap, fires) with zero counts;
// with_comm is set when `comm_size` > 0.
proto::DemoHeader MakeDemoHeader(const core::EnvSpec& spec, proto::DemoSource source,
                                 const std::string& generator, uint64_t seed, int comm_size = 0);

// Checks the header on its own: a known preset whose layout (classes, map, vision) it has, the
// cap in [1, core::kMaxEpisodeSteps], fires in [0, map cells], comm_size in [2, 256] with comm,
// counts >= 0.
Status ValidateDemoHeader(const proto::DemoHeader& header);

// Checks one episode against the header: length in [1, max_steps], obs / actions / messages
// sizes, action and message ranges, observations finite and in the env's [-1, 1]
// (core::kObsLimit). Messages do not name a file.
Status ValidateDemoEpisode(const proto::DemoHeader& header, const proto::DemoEpisode& episode);

// Checks that demonstrations recorded under `header` fit `spec`: same preset, map, vision and
// class layout (names, counts, obs sizes, actions). The cap and fire count may differ (§4.5).
Status CheckDemoHeaderMatchesSpec(const proto::DemoHeader& header, const core::EnvSpec& spec);

// Writes `episodes` under a copy of `header` whose num_episodes / num_steps are filled from the
// episodes; the header and every episode are validated first, so nothing unreadable is written.
// Atomic: readers see the old file or the whole new one.
Status WriteDemoFile(const std::string& path, const proto::DemoHeader& header,
                     const std::vector<proto::DemoEpisode>& episodes);

// Reads and validates a whole file. When `expected` is not null the header must also match it
// (CheckDemoHeaderMatchesSpec). Errors: NotFound for a missing file, DataLoss for a truncated
// or corrupt one, InvalidArgument for a valid file of another environment.
StatusOr<Demonstrations> ReadDemoFile(const std::string& path, const core::EnvSpec* expected = nullptr);

// The same for a file's bytes already in memory (`path` names it in errors; the fuzz target
// tests/fuzz/demo_file_fuzz.cc calls it).
StatusOr<Demonstrations> ParseDemoFile(const std::string& path, std::string_view data,
                                       const core::EnvSpec* expected = nullptr);

}  // namespace mixture::envs
