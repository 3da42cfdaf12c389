// Fuzzes the validation of every DDS sample a role takes from the network (common/dds/messages.h):
// Trajectory (ValidateTrajectory, then FromMessage), PolicyWeights (ValidateWeights),
// Demonstration (FromMessage against the run's demo header), Metrics (MetricValues), SampleRequest
// (ValidateSampleRequest), Control (ValidateControl) and the demonstration origin
// (ParseDemoOrigin). The IDL structs are built from the fuzz bytes as Cyclone DDS delivers them:
// fixed strings possibly without a terminator, each sequence with _length elements behind _buffer
// (null when empty), enum fields with any 32-bit value; lengths and scalars are mostly the ones
// the run expects (or on the bounds), so the checks behind the first ones are reached. An
// accepted SampleRequest or Control is checked against the rules once more here.
#include <fuzzer/FuzzedDataProvider.h>

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "common/dds/messages.h"
#include "core/env_spec.h"
#include "envs/demos/demo_io.h"

namespace {

using mixture::core::EnvSpec;

// Owns the buffers the message's sequences point at for one input.
struct Arena {
  std::vector<std::vector<float>> floats;
  std::vector<std::vector<int32_t>> ints;
  std::vector<std::vector<uint8_t>> octets;
};

// The expected size most of the time, else a small or shifted one.
int64_t PickLength(FuzzedDataProvider& in, int64_t expected) {
  switch (in.ConsumeIntegralInRange(0, 7)) {
    case 0: return in.ConsumeIntegralInRange<int64_t>(0, 64);
    case 1: return expected + 1;
    case 2: return expected > 0 ? expected - 1 : 0;
    default: return expected;
  }
}

template <typename Seq, typename T>
void Fill(Seq* seq, std::vector<std::vector<T>>* store, int64_t n, FuzzedDataProvider& in,
          T lo, T hi) {
  if (n < 0) n = 0;
  if (n > 1 << 16) n = 1 << 16;
  std::vector<T> v(static_cast<size_t>(n));
  for (T& x : v) {
    if constexpr (std::is_floating_point_v<T>) {
      x = in.ConsumeBool() ? in.ConsumeFloatingPointInRange<T>(lo, hi) : in.ConsumeFloatingPoint<T>();
    } else {
      x = in.ConsumeBool() ? in.ConsumeIntegralInRange<T>(lo, hi) : in.ConsumeIntegral<T>();
    }
  }
  store->push_back(std::move(v));
  seq->_buffer = n == 0 ? nullptr : store->back().data();
  seq->_length = seq->_maximum = static_cast<uint32_t>(n);
  seq->_release = false;
}

template <size_t N>
void FillString(char (&dst)[N], FuzzedDataProvider& in, const std::string& likely) {
  const std::string s = in.ConsumeBool() ? likely : in.ConsumeBytesAsString(N);
  std::memset(dst, 0, N);
  std::memcpy(dst, s.data(), std::min(s.size(), N));  // may leave no terminator
}

void FuzzTrajectory(FuzzedDataProvider& in, const EnvSpec& spec, Arena& a) {
  const int comm = in.ConsumeBool() ? 0 : mixture::core::kCommSize;
  const int hidden = in.ConsumeIntegralInRange(0, 8);
  const mixture::dds::ChunkShape shape = mixture::dds::MakeChunkShape(spec, comm, hidden, 42);
  mixture_msg_Trajectory m{};
  FillString(m.preset, in, spec.preset);
  m.layout_hash = in.ConsumeBool() ? 42 : in.ConsumeIntegral<uint64_t>();
  m.policy_version = in.ConsumeIntegralInRange<int64_t>(-1, 3);
  m.env_index = in.ConsumeIntegralInRange<int32_t>(-1, 3);
  m.length = in.ConsumeBool() ? in.ConsumeIntegralInRange(-1, 40) : in.ConsumeIntegral<int32_t>();
  m.num_agents = in.ConsumeBool() ? shape.num_agents : in.ConsumeIntegral<int32_t>();
  m.obs_size = in.ConsumeBool() ? shape.obs_size : in.ConsumeIntegral<int32_t>();
  m.hidden_size = in.ConsumeBool() ? hidden : in.ConsumeIntegral<int32_t>();
  const int64_t T = m.length > 0 && m.length <= 40 ? m.length : 1, N = shape.num_agents;
  const int64_t S = in.ConsumeIntegralInRange<int64_t>(0, 4);
  Fill(&m.obs, &a.floats, PickLength(in, T * shape.obs_size), in, -1.0f, 1.0f);
  Fill(&m.actions, &a.ints, PickLength(in, T * N), in, -1, 9);
  Fill(&m.messages, &a.ints, PickLength(in, comm > 0 ? T * N : 0), in, -1, 27);
  Fill(&m.log_probs, &a.floats, PickLength(in, T * N), in, -10.0f, 0.0f);
  Fill(&m.env_rewards, &a.floats, PickLength(in, T * N), in, -1.0f, 1.0f);
  Fill(&m.terminals, &a.octets, PickLength(in, T), in, uint8_t{0}, uint8_t{1});
  Fill(&m.segment_starts, &a.ints, PickLength(in, S), in, 0, static_cast<int32_t>(T));
  Fill(&m.segment_hidden, &a.floats, PickLength(in, S * N * hidden), in, -1.0f, 1.0f);
  const int64_t episodes = in.ConsumeIntegralInRange<int64_t>(0, 4);
  Fill(&m.episode_lengths, &a.ints, PickLength(in, episodes), in, 0, static_cast<int32_t>(T));
  Fill(&m.episode_won, &a.octets, PickLength(in, episodes), in, uint8_t{0}, uint8_t{1});
  if (mixture::dds::ValidateTrajectory(m, shape).ok()) {
    const mixture::core::TrajectoryChunk chunk = mixture::dds::FromMessage(m);
    if (chunk.length != m.length) __builtin_trap();
  }
}

void FuzzWeights(FuzzedDataProvider& in, Arena& a) {
  mixture_msg_PolicyWeights m{};
  const size_t expected = in.ConsumeIntegralInRange<size_t>(0, 256);
  m.version = in.ConsumeIntegralInRange<int64_t>(-2, 5);
  m.iteration = in.ConsumeIntegral<int64_t>();
  m.env_steps = in.ConsumeIntegral<int64_t>();
  FillString(m.preset, in, "pp_easy");
  m.layout_hash = in.ConsumeBool() ? 7 : in.ConsumeIntegral<uint64_t>();
  Fill(&m.values, &a.floats, PickLength(in, static_cast<int64_t>(expected)), in, -3.0f, 3.0f);
  (void)mixture::dds::ValidateWeights(m, 7, expected);
}

void FuzzDemonstration(FuzzedDataProvider& in, const EnvSpec& spec, Arena& a) {
  const int comm = in.ConsumeBool() ? 0 : mixture::core::kCommSize;
  const mixture::proto::DemoHeader header =
      mixture::envs::MakeDemoHeader(spec, mixture::proto::DEMO_SOURCE_HUMAN, "fuzz", 1, comm);
  mixture_msg_Demonstration m{};
  m.source_id = in.ConsumeIntegralInRange(-2, 3);
  m.episode = in.ConsumeIntegralInRange<int64_t>(-2, 3);
  FillString(m.preset, in, spec.preset);
  m.length = in.ConsumeBool() ? in.ConsumeIntegralInRange(-1, 40) : in.ConsumeIntegral<int32_t>();
  m.num_agents = in.ConsumeIntegral<int32_t>();
  m.obs_size = in.ConsumeIntegral<int32_t>();
  m.comm_size = in.ConsumeBool() ? comm : in.ConsumeIntegral<int32_t>();
  m.won = in.ConsumeBool();
  const int64_t T = m.length > 0 && m.length <= 40 ? m.length : 1;
  Fill(&m.obs, &a.floats, PickLength(in, T * spec.team_obs_size(0)), in, -1.0f, 1.0f);
  Fill(&m.actions, &a.ints, PickLength(in, T * spec.num_agents()), in, -1, 9);
  Fill(&m.messages, &a.ints, PickLength(in, comm > 0 ? T * spec.num_agents() : 0), in, -1, 27);
  auto e = mixture::dds::FromMessage(m, header);
  if (e.ok() && !mixture::envs::ValidateDemoEpisode(header, *e).ok()) __builtin_trap();
}

void FuzzMetrics(FuzzedDataProvider& in) {
  std::vector<mixture_msg_Metric> values(in.ConsumeIntegralInRange(0, 8));
  for (auto& v : values) {
    FillString(v.name, in, "eval_steps_to_win");
    v.value = in.ConsumeFloatingPoint<double>();
  }
  mixture_msg_Metrics m{};
  FillString(m.source, in, "actor/0");
  FillString(m.role, in, "actor");
  m.values._buffer = values.empty() ? nullptr : values.data();
  m.values._length = m.values._maximum = static_cast<uint32_t>(values.size());
  (void)mixture::dds::MetricValues(m);
}

// A valid-looking value, a bound or its neighbour, or any value.
int64_t PickScalar(FuzzedDataProvider& in, int64_t likely, int64_t bound) {
  switch (in.ConsumeIntegralInRange(0, 5)) {
    case 0: return in.ConsumeIntegral<int64_t>();
    case 1: {
      int64_t v;  // saturates at the ends of int64
      return __builtin_add_overflow(bound, in.ConsumeIntegralInRange<int64_t>(-1, 1), &v) ? bound : v;
    }
    case 2: return in.ConsumeIntegralInRange<int64_t>(-2, 2);
    default: return likely;
  }
}

// An enum field set to an enumerator most of the time, else to any 32-bit value.
template <typename E>
void FillEnum(E* field, FuzzedDataProvider& in, int32_t enumerators) {
  const int32_t v = in.ConsumeBool() ? in.ConsumeIntegralInRange<int32_t>(0, enumerators - 1)
                                     : in.ConsumeIntegral<int32_t>();
  std::memcpy(field, &v, sizeof(v));
}

int32_t RawValue(const void* field) {
  int32_t v;
  std::memcpy(&v, field, sizeof(v));
  return v;
}

void FuzzSampleRequest(FuzzedDataProvider& in) {
  mixture_msg_SampleRequest m{};
  m.learner_id = static_cast<int32_t>(PickScalar(in, 0, 0));
  m.request_id = PickScalar(in, 1700000000000000, 1);
  FillEnum(&m.table, in, 2);
  m.team_steps = PickScalar(in, 256, mixture::dds::kMaxRequestTeamSteps);
  m.current_version = PickScalar(in, 3, 0);
  m.min_policy_version = PickScalar(in, m.current_version, m.current_version);
  m.first_episode = PickScalar(in, 4, 0);
  if (!mixture::dds::ValidateSampleRequest(m).ok()) return;
  const int32_t table = RawValue(&m.table);
  if (m.learner_id < 0 || m.request_id < 1 || (table != 0 && table != 1) || m.team_steps < 0 ||
      m.team_steps > mixture::dds::kMaxRequestTeamSteps || m.min_policy_version < 0 ||
      m.min_policy_version > m.current_version || (table == 1 && m.first_episode < 0)) {
    __builtin_trap();  // accepted a request the rules refuse
  }
}

void FuzzControl(FuzzedDataProvider& in) {
  mixture_msg_Control m{};
  m.generation = PickScalar(in, 1700000000000000000, 0);
  FillEnum(&m.command, in, 3);
  if (!mixture::dds::ValidateControl(m).ok()) return;
  const int32_t command = RawValue(&m.command);
  if (m.generation <= 0 || command < 0 || command > 2) __builtin_trap();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* bytes, size_t size) {
  FuzzedDataProvider in(bytes, size);
  const auto& presets = mixture::core::PresetNames();
  const std::string preset = presets[in.ConsumeIntegralInRange<size_t>(0, presets.size() - 1)];
  auto spec = mixture::core::MakeEnvSpec(preset);
  if (!spec.ok()) __builtin_trap();  // every listed preset must build
  Arena arena;
  switch (in.ConsumeIntegralInRange(0, 6)) {
    case 0: FuzzTrajectory(in, **spec, arena); break;
    case 1: FuzzWeights(in, arena); break;
    case 2: FuzzDemonstration(in, **spec, arena); break;
    case 3: FuzzMetrics(in); break;
    case 5: FuzzSampleRequest(in); break;
    case 6: FuzzControl(in); break;
    default: {
      int32_t source = 0;
      int64_t episode = 0;
      (void)mixture::dds::ParseDemoOrigin(in.ConsumeRemainingBytesAsString(), &source, &episode);
    }
  }
  return 0;
}
