#include "envs/demos/demo_io.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <string_view>

#include "common/file_util.h"

namespace mixture::envs {
namespace {

using proto::DemoEpisode;
using proto::DemoHeader;

constexpr size_t kPreambleSize = kDemoMagicSize + 4;    // magic + fixed32 version
constexpr uint64_t kMaxRecordSize = uint64_t{1} << 30;  // well below protobuf's 2 GiB limit
constexpr int kMaxVarintBytes = 10;
constexpr int kMaxDemoCommSize = 256;  // message symbols of a with_comm file (experiments: 26)

void AppendFixed32(uint32_t v, std::string* out) {
  for (int b = 0; b < 4; ++b) out->push_back(static_cast<char>((v >> (8 * b)) & 0xFF));
}

void AppendVarint(uint64_t v, std::string* out) {
  while (v >= 0x80) {
    out->push_back(static_cast<char>((v & 0x7F) | 0x80));
    v >>= 7;
  }
  out->push_back(static_cast<char>(v));
}

uint32_t LoadFixed32(const char* p) {
  uint32_t v = 0;
  for (int b = 0; b < 4; ++b) v |= uint32_t{static_cast<uint8_t>(p[b])} << (8 * b);
  return v;
}

// Appends one record: varint length, message bytes, fixed32 CRC-32 of the bytes.
Status AppendRecord(const google::protobuf::MessageLite& message, std::string* out) {
  const size_t size = message.ByteSizeLong();
  if (size > kMaxRecordSize) {
    return InvalidArgumentError("record of " + std::to_string(size) + " bytes exceeds the " +
                                std::to_string(kMaxRecordSize) + "-byte limit");
  }
  std::string bytes;
  if (!message.SerializeToString(&bytes)) return InternalError("protobuf serialization failed");
  AppendVarint(bytes.size(), out);
  out->append(bytes);
  AppendFixed32(Crc32(bytes.data(), bytes.size()), out);
  return Status::Ok();
}

std::string Offset(size_t offset) { return "byte offset " + std::to_string(offset); }

// "header (byte offset 12)" or "episode 3 (byte offset 1234)".
std::string Where(int64_t episode, size_t offset) {
  const std::string what = episode < 0 ? "header" : "episode " + std::to_string(episode);
  return what + " (" + Offset(offset) + ")";
}

// Reads the record starting at `*pos`, checks its bounds and CRC and advances `*pos` past it.
// Errors describe the problem without naming the file.
Status ReadRecord(std::string_view data, size_t* pos, std::string_view* payload) {
  const size_t start = *pos;
  uint64_t length = 0;
  size_t p = start;
  for (int i = 0;; ++i) {
    if (p >= data.size()) return DataLossError("truncated inside the record length varint");
    if (i == kMaxVarintBytes) return DataLossError("record length varint longer than 10 bytes");
    const uint8_t byte = static_cast<uint8_t>(data[p++]);
    length |= uint64_t{byte & 0x7Fu} << (7 * i);
    if ((byte & 0x80) == 0) break;
  }
  if (length > kMaxRecordSize) {
    return DataLossError("record length " + std::to_string(length) + " exceeds the " +
                         std::to_string(kMaxRecordSize) + "-byte limit");
  }
  const size_t remaining = data.size() - p;
  if (length + 4 > remaining) {
    return DataLossError("truncated: record declares " + std::to_string(length) +
                         " bytes + 4 CRC bytes at " + Offset(p) + " but only " +
                         std::to_string(remaining) + " bytes remain");
  }
  *payload = data.substr(p, length);
  const uint32_t stored = LoadFixed32(data.data() + p + length);
  const uint32_t computed = Crc32(payload->data(), payload->size());
  if (stored != computed) {
    return DataLossError("CRC mismatch (stored " + std::to_string(stored) + ", computed " +
                         std::to_string(computed) + ")");
  }
  *pos = p + length + 4;
  return Status::Ok();
}

template <typename Message>
bool ParseMessage(std::string_view payload, Message* message) {
  return message->ParseFromArray(payload.data(), static_cast<int>(payload.size()));
}

int64_t TotalObsSize(const DemoHeader& header) {
  int64_t total = 0;
  for (const auto& c : header.classes()) total += int64_t{c.count()} * c.obs_size();
  return total;
}

int64_t NumAgents(const DemoHeader& header) {
  int64_t total = 0;
  for (const auto& c : header.classes()) total += c.count();
  return total;
}

// Number of actions of each agent, environment order (classes are contiguous).
std::vector<int> AgentNumActions(const DemoHeader& header) {
  std::vector<int> out;
  for (const auto& c : header.classes()) out.insert(out.end(), c.count(), c.num_actions());
  return out;
}

std::string StepAgent(int64_t t, int64_t agent) {
  return "step " + std::to_string(t) + " agent " + std::to_string(agent);
}

Status CheckRange(const google::protobuf::RepeatedField<int32_t>& values,
                  const std::vector<int>& limits, const char* what) {
  const int64_t n = static_cast<int64_t>(limits.size());
  for (int64_t k = 0; k < values.size(); ++k) {
    const int32_t v = values.Get(static_cast<int>(k));
    const int limit = limits[k % n];
    if (v < 0 || v >= limit) {
      return InvalidArgumentError(std::string(what) + " at " + StepAgent(k / n, k % n) + " is " +
                                  std::to_string(v) + ", outside [0, " + std::to_string(limit) +
                                  ")");
    }
  }
  return Status::Ok();
}

Status CheckSize(int64_t actual, int64_t expected, const char* what, const std::string& shape) {
  if (actual == expected) return Status::Ok();
  return InvalidArgumentError(std::string(what) + " has " + std::to_string(actual) +
                              " values, expected " + shape + " = " + std::to_string(expected));
}

Status CheckClass(const proto::AgentClassInfo& c, int index) {
  const std::string where = "class " + std::to_string(index) + " '" + c.name() + "'";
  if (c.name().empty()) return InvalidArgumentError(where + ": empty name");
  if (c.count() < 1) return InvalidArgumentError(where + ": count must be >= 1");
  if (c.obs_size() < 1) return InvalidArgumentError(where + ": obs_size must be >= 1");
  if (c.num_actions() < 1) return InvalidArgumentError(where + ": num_actions must be >= 1");
  return Status::Ok();
}

// Reads the preamble and the header record; `*pos` ends after the header.
Status ReadPreambleAndHeader(const std::string& path, std::string_view data, size_t* pos,
                             DemoHeader* header) {
  const size_t prefix = std::min<size_t>(data.size(), kDemoMagicSize);
  if (std::memcmp(data.data(), kDemoMagic, prefix) != 0) {
    return DataLossError(path + ": not a demonstration file (wrong magic at " + Offset(0) + ")");
  }
  if (data.size() < kPreambleSize) {
    return DataLossError(path + ": truncated: " + std::to_string(data.size()) +
                         " bytes, shorter than the " + std::to_string(kPreambleSize) +
                         "-byte preamble (file ends at " + Offset(data.size()) + ")");
  }
  const uint32_t version = LoadFixed32(data.data() + kDemoMagicSize);
  if (version != kDemoFormatVersion) {
    return DataLossError(path + ": unsupported format version " + std::to_string(version) + " at " +
                         Offset(kDemoMagicSize) + " (this build reads version " +
                         std::to_string(kDemoFormatVersion) + ")");
  }
  *pos = kPreambleSize;
  std::string_view payload;
  Status st = ReadRecord(data, pos, &payload);
  if (!st.ok()) return DataLossError(path + ": " + Where(-1, kPreambleSize) + ": " + st.message());
  if (!ParseMessage(payload, header)) {
    return DataLossError(path + ": " + Where(-1, kPreambleSize) + ": unparsable DemoHeader");
  }
  st = ValidateDemoHeader(*header);
  if (!st.ok()) return DataLossError(path + ": " + Where(-1, kPreambleSize) + ": " + st.message());
  return Status::Ok();
}

// Reads the header's num_episodes episodes starting at `pos` and checks the step total and
// that nothing follows them.
Status ReadEpisodes(const std::string& path, std::string_view data, size_t pos,
                    Demonstrations* demos) {
  const DemoHeader& header = demos->header;
  int64_t steps = 0;
  for (int64_t k = 0; k < header.num_episodes(); ++k) {
    if (pos == data.size()) {
      return DataLossError(path + ": truncated: file ends at " + Offset(pos) + " after " +
                           std::to_string(k) + " of " + std::to_string(header.num_episodes()) +
                           " episodes (episode " + std::to_string(k) + " missing)");
    }
    const size_t start = pos;
    std::string_view payload;
    Status st = ReadRecord(data, &pos, &payload);
    if (!st.ok()) return DataLossError(path + ": " + Where(k, start) + ": " + st.message());
    DemoEpisode episode;
    if (!ParseMessage(payload, &episode)) {
      return DataLossError(path + ": " + Where(k, start) + ": unparsable DemoEpisode");
    }
    st = ValidateDemoEpisode(header, episode);
    if (!st.ok()) return DataLossError(path + ": " + Where(k, start) + ": " + st.message());
    steps += episode.length();
    if (steps > header.num_steps()) {
      return DataLossError(path + ": " + Where(k, start) + ": episodes hold more steps than the " +
                           "header's num_steps " + std::to_string(header.num_steps()));
    }
    demos->episodes.push_back(std::move(episode));
  }
  if (steps != header.num_steps()) {
    return DataLossError(path + ": the " + std::to_string(header.num_episodes()) +
                         " episodes hold " + std::to_string(steps) +
                         " steps but the header declares " + std::to_string(header.num_steps()) +
                         " (file ends at " + Offset(pos) + ")");
  }
  if (pos != data.size()) {
    return DataLossError(path + ": " + std::to_string(data.size() - pos) + " trailing bytes at " +
                         Offset(pos) + " after the last of " +
                         std::to_string(header.num_episodes()) + " episodes");
  }
  return Status::Ok();
}

}  // namespace

proto::DemoHeader MakeDemoHeader(const core::EnvSpec& spec, proto::DemoSource source,
                                 const std::string& generator, uint64_t seed, int comm_size) {
  DemoHeader header;
  header.set_preset(spec.preset);
  for (const core::AgentClass& c : spec.classes) {
    proto::AgentClassInfo* info = header.add_classes();
    info->set_name(c.name);
    info->set_count(c.count);
    info->set_obs_size(c.obs_size);
    info->set_num_actions(c.num_actions);
  }
  header.set_map_size(spec.map_size);
  header.set_vision(spec.vision);
  header.set_max_steps(spec.max_steps);
  header.set_n_fires(spec.n_fires);
  header.set_source(source);
  header.set_with_comm(comm_size > 0);
  header.set_comm_size(comm_size);
  header.set_seed(seed);
  header.set_generator(generator);
  return header;
}

namespace {

// The header's preset must be one this build knows, with its layout (classes, map, vision);
// the cap and fire count may differ from the preset's (§4.5) but stay within bounds.
Status CheckHeaderPreset(const proto::DemoHeader& header) {
  auto spec = core::MakeEnvSpec(header.preset());
  if (!spec.ok()) return InvalidArgumentError("preset: " + spec.status().message());
  RETURN_IF_ERROR(CheckDemoHeaderMatchesSpec(header, **spec));
  if (header.max_steps() < 1 || header.max_steps() > core::kMaxEpisodeSteps) {
    return InvalidArgumentError("max_steps " + std::to_string(header.max_steps()) +
                                " outside [1, " + std::to_string(core::kMaxEpisodeSteps) + "]");
  }
  const int cells = (*spec)->map_size * (*spec)->map_size;
  if (header.n_fires() < 0 || header.n_fires() > cells) {
    return InvalidArgumentError("n_fires " + std::to_string(header.n_fires()) + " outside [0, " +
                                std::to_string(cells) + "]");
  }
  return Status::Ok();
}

}  // namespace

Status ValidateDemoHeader(const proto::DemoHeader& header) {
  if (header.preset().empty()) return InvalidArgumentError("empty preset");
  if (header.classes_size() == 0) return InvalidArgumentError("no agent classes");
  for (int c = 0; c < header.classes_size(); ++c) RETURN_IF_ERROR(CheckClass(header.classes(c), c));
  RETURN_IF_ERROR(CheckHeaderPreset(header));
  if (!proto::DemoSource_IsValid(header.source())) {
    return InvalidArgumentError("unknown source " + std::to_string(header.source()));
  }
  if (header.with_comm() && (header.comm_size() < 2 || header.comm_size() > kMaxDemoCommSize)) {
    return InvalidArgumentError("with_comm needs comm_size in [2, " +
                                std::to_string(kMaxDemoCommSize) + "], got " +
                                std::to_string(header.comm_size()));
  }
  if (!header.with_comm() && header.comm_size() != 0) {
    return InvalidArgumentError("comm_size " + std::to_string(header.comm_size()) +
                                " without with_comm");
  }
  if (header.num_episodes() < 0 || header.num_steps() < 0) {
    return InvalidArgumentError("negative num_episodes or num_steps");
  }
  return Status::Ok();
}

namespace {

// Human episodes: one finite, non-negative duration per step (at most a day), or none.
Status ValidateStepSeconds(const proto::DemoEpisode& episode) {
  if (episode.step_seconds_size() == 0) return Status::Ok();
  RETURN_IF_ERROR(CheckSize(episode.step_seconds_size(), episode.length(), "step_seconds",
                            "length (or none)"));
  for (int k = 0; k < episode.step_seconds_size(); ++k) {
    const float s = episode.step_seconds(k);
    if (!std::isfinite(s) || s < 0 || s > 86400) {
      return InvalidArgumentError("step_seconds at step " + std::to_string(k) + " is " +
                                  std::to_string(s) + ", outside [0, 86400]");
    }
  }
  return Status::Ok();
}

// Human episodes' per-step away seconds (T values in [0, 86400], or none) and per robot choice
// seconds (T x n values, -1 or in [0, 86400], or none).
Status ValidateHumanTiming(const proto::DemoHeader& header, const proto::DemoEpisode& episode) {
  auto check = [](const google::protobuf::RepeatedField<float>& v, const char* name, float lo) {
    for (int k = 0; k < v.size(); ++k) {
      const float x = v.Get(k);
      if (!std::isfinite(x) || x < lo || x > 86400 || (x < 0 && x != -1)) {
        return InvalidArgumentError(std::string(name) + " [" + std::to_string(k) + "] is " + std::to_string(x) +
                                    (lo < 0 ? ", neither -1 nor in [0, 86400]" : ", outside [0, 86400]"));
      }
    }
    return Status::Ok();
  };
  int agents = 0;
  for (const auto& c : header.classes()) agents += c.count();
  const int64_t t = episode.length();
  if (episode.away_seconds_size() != 0) {
    RETURN_IF_ERROR(CheckSize(episode.away_seconds_size(), t, "away_seconds", "length (or none)"));
    RETURN_IF_ERROR(check(episode.away_seconds(), "away_seconds", 0));
  }
  if (episode.choice_seconds_size() != 0) {
    RETURN_IF_ERROR(CheckSize(episode.choice_seconds_size(), t * agents, "choice_seconds",
                              "length x agents (or none)"));
    RETURN_IF_ERROR(check(episode.choice_seconds(), "choice_seconds", -1));
  }
  if (episode.message_choice_seconds_size() != 0) {
    if (!header.with_comm()) return InvalidArgumentError("message_choice_seconds without with_comm");
    RETURN_IF_ERROR(CheckSize(episode.message_choice_seconds_size(), t * agents, "message_choice_seconds",
                              "length x agents (or none)"));
    RETURN_IF_ERROR(check(episode.message_choice_seconds(), "message_choice_seconds", -1));
  }
  return Status::Ok();
}

}  // namespace

Status ValidateDemoEpisode(const proto::DemoHeader& header, const proto::DemoEpisode& episode) {
  const int64_t t = episode.length();
  if (t < 1 || t > header.max_steps()) {
    return InvalidArgumentError("length " + std::to_string(t) + " outside [1, max_steps " +
                                std::to_string(header.max_steps()) + "]");
  }
  const int64_t n = NumAgents(header);
  const int64_t obs_size = TotalObsSize(header);
  RETURN_IF_ERROR(CheckSize(episode.obs_size(), t * obs_size, "obs", "length x total obs size"));
  RETURN_IF_ERROR(CheckSize(episode.actions_size(), t * n, "actions", "length x agents"));
  RETURN_IF_ERROR(CheckSize(episode.messages_size(), header.with_comm() ? t * n : 0, "messages",
                            header.with_comm() ? "length x agents" : "none without comm"));
  RETURN_IF_ERROR(CheckRange(episode.actions(), AgentNumActions(header), "action"));
  if (header.with_comm()) {
    const std::vector<int> limits(n, header.comm_size());
    RETURN_IF_ERROR(CheckRange(episode.messages(), limits, "message"));
  }
  for (int k = 0; k < episode.obs_size(); ++k) {
    const float v = episode.obs(k);
    if (!std::isfinite(v)) {
      return InvalidArgumentError("non-finite obs value at step " + std::to_string(k / obs_size) +
                                  " index " + std::to_string(k % obs_size));
    }
    if (v < -core::kObsLimit || v > core::kObsLimit) {
      return InvalidArgumentError("obs value " + std::to_string(v) + " at step " +
                                  std::to_string(k / obs_size) + " index " +
                                  std::to_string(k % obs_size) + " outside the env's [-1, 1]");
    }
  }
  RETURN_IF_ERROR(ValidateStepSeconds(episode));
  return ValidateHumanTiming(header, episode);
}

Status CheckDemoHeaderMatchesSpec(const proto::DemoHeader& header, const core::EnvSpec& spec) {
  if (header.preset() != spec.preset) {
    return InvalidArgumentError("preset '" + header.preset() + "', expected '" + spec.preset + "'");
  }
  if (header.map_size() != spec.map_size || header.vision() != spec.vision) {
    return InvalidArgumentError("map " + std::to_string(header.map_size()) + " vision " +
                                std::to_string(header.vision()) + ", expected map " +
                                std::to_string(spec.map_size) + " vision " +
                                std::to_string(spec.vision));
  }
  if (header.classes_size() != spec.num_classes()) {
    return InvalidArgumentError(std::to_string(header.classes_size()) +
                                " agent classes, expected " + std::to_string(spec.num_classes()));
  }
  for (int c = 0; c < spec.num_classes(); ++c) {
    const proto::AgentClassInfo& got = header.classes(c);
    const core::AgentClass& want = spec.classes[c];
    if (got.name() != want.name || got.count() != want.count || got.obs_size() != want.obs_size ||
        got.num_actions() != want.num_actions) {
      return InvalidArgumentError(
          "class " + std::to_string(c) + " is " + got.name() + " x" + std::to_string(got.count()) +
          " (obs " + std::to_string(got.obs_size()) + ", actions " +
          std::to_string(got.num_actions()) + "), expected " + want.name + " x" +
          std::to_string(want.count) + " (obs " + std::to_string(want.obs_size) + ", actions " +
          std::to_string(want.num_actions) + ")");
    }
  }
  return Status::Ok();
}

Status WriteDemoFile(const std::string& path, const proto::DemoHeader& header,
                     const std::vector<proto::DemoEpisode>& episodes) {
  DemoHeader filled = header;
  filled.set_num_episodes(static_cast<int64_t>(episodes.size()));
  int64_t steps = 0;
  for (const DemoEpisode& e : episodes) steps += e.length();
  filled.set_num_steps(steps);
  Status st = ValidateDemoHeader(filled);
  if (!st.ok()) return InvalidArgumentError(path + ": header: " + st.message());
  for (size_t k = 0; k < episodes.size(); ++k) {
    st = ValidateDemoEpisode(filled, episodes[k]);
    if (!st.ok())
      return InvalidArgumentError(path + ": episode " + std::to_string(k) + ": " + st.message());
  }
  std::string data(kDemoMagic, kDemoMagicSize);
  AppendFixed32(kDemoFormatVersion, &data);
  st = AppendRecord(filled, &data);
  if (!st.ok()) return InvalidArgumentError(path + ": header: " + st.message());
  for (size_t k = 0; k < episodes.size(); ++k) {
    st = AppendRecord(episodes[k], &data);
    if (!st.ok())
      return InvalidArgumentError(path + ": episode " + std::to_string(k) + ": " + st.message());
  }
  return WriteFileAtomically(path, data);
}

StatusOr<Demonstrations> ReadDemoFile(const std::string& path, const core::EnvSpec* expected) {
  ASSIGN_OR_RETURN(const std::string data, ReadFile(path));
  return ParseDemoFile(path, data, expected);
}

StatusOr<Demonstrations> ParseDemoFile(const std::string& path, std::string_view data,
                                       const core::EnvSpec* expected) {
  Demonstrations demos;
  size_t pos = 0;
  RETURN_IF_ERROR(ReadPreambleAndHeader(path, data, &pos, &demos.header));
  if (expected != nullptr) {
    Status st = CheckDemoHeaderMatchesSpec(demos.header, *expected);
    if (!st.ok()) {
      return InvalidArgumentError(path + ": " + Where(-1, kPreambleSize) +
                                  " does not match the environment: " + st.message());
    }
  }
  RETURN_IF_ERROR(ReadEpisodes(path, data, pos, &demos));
  return demos;
}

}  // namespace mixture::envs
