#include "common/dds/messages.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "common/logging.h"

namespace mixture::dds {
namespace {

template <typename Seq>
Status CheckLength(const Seq& seq, int64_t want, const char* field) {
  if (static_cast<int64_t>(seq._length) != want) {
    return InvalidArgumentError(std::string(field) + " has " + std::to_string(seq._length) +
                                " values, expected " + std::to_string(want));
  }
  if (want > 0 && seq._buffer == nullptr) return InvalidArgumentError(std::string(field) + " is null");
  return Status::Ok();
}

Status CheckFinite(const dds_sequence_float& seq, const char* field) {
  for (uint32_t i = 0; i < seq._length; ++i) {
    if (!std::isfinite(seq._buffer[i])) {
      return InvalidArgumentError(std::string(field) + "[" + std::to_string(i) + "] is not finite");
    }
  }
  return Status::Ok();
}

std::string Bounded(const char* s, size_t n) { return std::string(s, strnlen(s, n)); }

// An IDL enum field as the 32-bit value that arrived: a value outside the enumerators is no
// valid value of the C++ type, so it is read through its bytes, never as the enum.
template <typename E>
int32_t RawEnum(const E& field) {
  static_assert(sizeof(E) == sizeof(int32_t), "IDL enums are 32 bits");
  int32_t v;
  std::memcpy(&v, &field, sizeof(v));
  return v;
}

}  // namespace

ChunkShape MakeChunkShape(const core::EnvSpec& spec, int comm_size, int hidden,
                          uint64_t layout_hash) {
  ChunkShape s;
  s.preset = spec.preset;
  s.layout_hash = layout_hash;
  s.num_agents = spec.num_agents();
  s.obs_size = spec.team_obs_size(comm_size);
  s.hidden = hidden;
  s.comm_size = comm_size;
  for (int a = 0; a < spec.num_agents(); ++a) s.num_actions.push_back(spec.num_actions(a));
  return s;
}

void ToMessage(const core::TrajectoryChunk& c, int32_t actor_id, int64_t seq,
               const ChunkShape& shape, mixture_msg_Trajectory* m) {
  std::memset(m, 0, sizeof(*m));
  m->actor_id = actor_id;
  m->seq = seq;
  SetString(m->preset, shape.preset);
  m->layout_hash = shape.layout_hash;
  m->policy_version = c.policy_version;
  m->env_index = c.env_index;
  m->length = c.length;
  m->num_agents = shape.num_agents;
  m->obs_size = shape.obs_size;
  m->hidden_size = shape.hidden;
  Borrow(&m->obs, c.obs);
  Borrow(&m->actions, c.actions);
  Borrow(&m->messages, c.messages);
  Borrow(&m->log_probs, c.log_probs);
  Borrow(&m->env_rewards, c.env_rewards);
  Borrow(&m->terminals, c.terminals);
  Borrow(&m->segment_starts, c.segment_starts);
  Borrow(&m->segment_hidden, c.segment_hidden);
  Borrow(&m->episode_lengths, c.episode_lengths);
  Borrow(&m->episode_won, c.episode_won);
}

Status ValidateTrajectory(const mixture_msg_Trajectory& m, const ChunkShape& s) {
  const std::string preset = Bounded(m.preset, sizeof(m.preset));
  if (preset != s.preset) return InvalidArgumentError("preset '" + preset + "', expected " + s.preset);
  if (m.layout_hash != s.layout_hash) return InvalidArgumentError("layout_hash does not match the policy");
  if (m.num_agents != s.num_agents) return InvalidArgumentError("num_agents " + std::to_string(m.num_agents));
  if (m.obs_size != s.obs_size) return InvalidArgumentError("obs_size " + std::to_string(m.obs_size));
  if (m.hidden_size != s.hidden) return InvalidArgumentError("hidden_size " + std::to_string(m.hidden_size));
  if (m.policy_version < 0) return InvalidArgumentError("negative policy_version");
  if (m.env_index < 0) return InvalidArgumentError("negative env_index");
  if (m.length <= 0 || m.length > s.max_length) {
    return InvalidArgumentError("length " + std::to_string(m.length) + " outside [1, " +
                                std::to_string(s.max_length) + "]");
  }
  const int64_t T = m.length, N = s.num_agents;
  RETURN_IF_ERROR(CheckLength(m.obs, T * s.obs_size, "obs"));
  RETURN_IF_ERROR(CheckLength(m.actions, T * N, "actions"));
  RETURN_IF_ERROR(CheckLength(m.messages, s.comm_size > 0 ? T * N : 0, "messages"));
  RETURN_IF_ERROR(CheckLength(m.log_probs, T * N, "log_probs"));
  RETURN_IF_ERROR(CheckLength(m.env_rewards, T * N, "env_rewards"));
  RETURN_IF_ERROR(CheckLength(m.terminals, T, "terminals"));
  const int64_t S = m.segment_starts._length;
  if (S == 0 || m.segment_starts._buffer[0] != 0) return InvalidArgumentError("segment_starts must begin at 0");
  for (int64_t i = 1; i < S; ++i) {
    if (m.segment_starts._buffer[i] <= m.segment_starts._buffer[i - 1] ||
        m.segment_starts._buffer[i] >= T) {
      return InvalidArgumentError("segment_starts not increasing within the chunk");
    }
  }
  RETURN_IF_ERROR(CheckLength(m.segment_hidden, S * N * s.hidden, "segment_hidden"));
  if (m.terminals._buffer[T - 1] != 1) return InvalidArgumentError("the last step is not terminal");
  int64_t terminals = 0;
  for (int64_t t = 0; t < T; ++t) terminals += m.terminals._buffer[t] != 0;
  RETURN_IF_ERROR(CheckLength(m.episode_lengths, terminals, "episode_lengths"));
  RETURN_IF_ERROR(CheckLength(m.episode_won, terminals, "episode_won"));
  int64_t sum = 0;
  for (uint32_t e = 0; e < m.episode_lengths._length; ++e) {
    if (m.episode_lengths._buffer[e] <= 0) return InvalidArgumentError("episode_lengths not positive");
    sum += m.episode_lengths._buffer[e];
  }
  if (sum != T) return InvalidArgumentError("episode_lengths do not add up to length");
  for (int64_t i = 0; i < T * N; ++i) {
    const int a = m.actions._buffer[i];
    if (a < 0 || a >= s.num_actions[i % N]) {
      return InvalidArgumentError("actions[" + std::to_string(i) + "] = " + std::to_string(a) + " out of range");
    }
    if (s.comm_size > 0 && (m.messages._buffer[i] < 0 || m.messages._buffer[i] >= s.comm_size)) {
      return InvalidArgumentError("messages[" + std::to_string(i) + "] out of range");
    }
  }
  RETURN_IF_ERROR(CheckFinite(m.obs, "obs"));
  RETURN_IF_ERROR(CheckFinite(m.log_probs, "log_probs"));
  RETURN_IF_ERROR(CheckFinite(m.env_rewards, "env_rewards"));
  RETURN_IF_ERROR(CheckFinite(m.segment_hidden, "segment_hidden"));
  return Status::Ok();
}

core::TrajectoryChunk FromMessage(const mixture_msg_Trajectory& m) {
  core::TrajectoryChunk c;
  c.env_index = m.env_index;
  c.policy_version = m.policy_version;
  c.length = m.length;
  c.obs = CopyOut<float>(m.obs);
  c.actions = CopyOut<int32_t>(m.actions);
  c.messages = CopyOut<int32_t>(m.messages);
  c.log_probs = CopyOut<float>(m.log_probs);
  c.env_rewards = CopyOut<float>(m.env_rewards);
  c.terminals = CopyOut<uint8_t>(m.terminals);
  c.segment_starts = CopyOut<int32_t>(m.segment_starts);
  c.segment_hidden = CopyOut<float>(m.segment_hidden);
  c.episode_lengths = CopyOut<int32_t>(m.episode_lengths);
  c.episode_won = CopyOut<uint8_t>(m.episode_won);
  return c;
}

void ToMessage(const core::FlatWeights& w, int64_t version, int64_t iteration,
               int64_t env_steps, const std::string& preset, mixture_msg_PolicyWeights* m) {
  std::memset(m, 0, sizeof(*m));
  m->version = version;
  m->env_steps = env_steps;
  m->iteration = iteration;
  SetString(m->preset, preset);
  m->layout_hash = w.layout_hash;
  Borrow(&m->values, w.values);
}

Status ValidateWeights(const mixture_msg_PolicyWeights& m, uint64_t layout_hash,
                       size_t num_values) {
  if (m.layout_hash != layout_hash) {
    return InvalidArgumentError("policy layout hash does not match this process's model "
                                "(another preset, method or model size?)");
  }
  if (m.version < 0) return InvalidArgumentError("negative version");
  RETURN_IF_ERROR(CheckLength(m.values, static_cast<int64_t>(num_values), "values"));
  return CheckFinite(m.values, "values");
}

Status ValidateSampleRequest(const mixture_msg_SampleRequest& m) {
  auto bad = [](const char* field, int64_t value, const std::string& want) {
    return InvalidArgumentError(std::string(field) + " " + std::to_string(value) + ", expected " + want);
  };
  if (m.learner_id < 0) return bad("learner_id", m.learner_id, ">= 0");
  if (m.request_id < 1) return bad("request_id", m.request_id, ">= 1");
  const int32_t table = RawEnum(m.table);
  if (table != mixture_msg_TABLE_ONLINE && table != mixture_msg_TABLE_EXPERT) {
    return bad("table", table, "TABLE_ONLINE or TABLE_EXPERT");
  }
  if (m.team_steps < 0 || m.team_steps > kMaxRequestTeamSteps) {
    return bad("team_steps", m.team_steps, "in [0, " + std::to_string(kMaxRequestTeamSteps) + "]");
  }
  if (m.current_version < 0) return bad("current_version", m.current_version, ">= 0");
  if (m.min_policy_version < 0 || m.min_policy_version > m.current_version) {
    return bad("min_policy_version", m.min_policy_version,
               "in [0, current_version " + std::to_string(m.current_version) + "]");
  }
  if (table == mixture_msg_TABLE_EXPERT && m.first_episode < 0) {
    return bad("first_episode", m.first_episode, ">= 0");
  }
  return Status::Ok();
}

Status ValidateControl(const mixture_msg_Control& m) {
  const int32_t command = RawEnum(m.command);
  if (command != mixture_msg_COMMAND_RUN && command != mixture_msg_COMMAND_STOP &&
      command != mixture_msg_COMMAND_CHECKPOINT) {
    return InvalidArgumentError("command " + std::to_string(command) +
                                ", expected COMMAND_RUN, COMMAND_STOP or COMMAND_CHECKPOINT");
  }
  if (m.generation <= 0) {
    return InvalidArgumentError("generation " + std::to_string(m.generation) + ", expected > 0");
  }
  return Status::Ok();
}

std::string DemoOrigin(int32_t source_id, int64_t episode) {
  return std::to_string(source_id) + ":" + std::to_string(episode);
}

bool ParseDemoOrigin(const std::string& origin, int32_t* source_id, int64_t* episode) {
  const size_t colon = origin.find(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == origin.size()) return false;
  auto digits = [](const std::string& s) {
    return s.size() <= 18 && std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; });
  };
  const std::string a = origin.substr(0, colon), b = origin.substr(colon + 1);
  if (!digits(a) || !digits(b) || a.size() > 10) return false;
  const long long source = std::stoll(a);
  if (source > INT32_MAX) return false;
  *source_id = static_cast<int32_t>(source);
  *episode = std::stoll(b);
  return true;
}

void ToMessageWithOrigin(const proto::DemoEpisode& e, int64_t index, const proto::DemoHeader& header,
                         mixture_msg_Demonstration* m) {
  int32_t source = -1;
  int64_t episode = index;
  if (!ParseDemoOrigin(e.origin(), &source, &episode)) {
    source = -1;
    episode = index;
  }
  ToMessage(e, source, episode, header, m);
}

void ToMessage(const proto::DemoEpisode& e, int32_t source_id, int64_t index,
               const proto::DemoHeader& header, mixture_msg_Demonstration* m) {
  std::memset(m, 0, sizeof(*m));
  m->source_id = source_id;
  m->episode = index;
  SetString(m->preset, header.preset());
  m->length = e.length();
  int agents = 0, obs = 0;
  for (const auto& c : header.classes()) {
    agents += c.count();
    obs += c.count() * c.obs_size();
  }
  m->num_agents = agents;
  m->obs_size = obs;
  m->comm_size = header.with_comm() ? header.comm_size() : 0;
  m->won = e.won();
  m->obs._buffer = const_cast<float*>(e.obs().data());
  m->obs._length = m->obs._maximum = e.obs_size();
  m->actions._buffer = const_cast<int32_t*>(e.actions().data());
  m->actions._length = m->actions._maximum = e.actions_size();
  m->messages._buffer = const_cast<int32_t*>(e.messages().data());
  m->messages._length = m->messages._maximum = e.messages_size();
}

StatusOr<proto::DemoEpisode> FromMessage(const mixture_msg_Demonstration& m,
                                         const proto::DemoHeader& header) {
  const std::string preset = Bounded(m.preset, sizeof(m.preset));
  if (preset != header.preset()) {
    return InvalidArgumentError("demonstration of preset '" + preset + "', expected " + header.preset());
  }
  const int comm = header.with_comm() ? header.comm_size() : 0;
  if (m.comm_size != comm) return InvalidArgumentError("comm_size " + std::to_string(m.comm_size));
  if (m.length <= 0 || m.length > header.max_steps()) return InvalidArgumentError("length out of range");
  proto::DemoEpisode e;
  e.set_length(m.length);
  e.set_won(m.won);
  e.mutable_obs()->Add(m.obs._buffer, m.obs._buffer + m.obs._length);
  e.mutable_actions()->Add(m.actions._buffer, m.actions._buffer + m.actions._length);
  e.mutable_messages()->Add(m.messages._buffer, m.messages._buffer + m.messages._length);
  RETURN_IF_ERROR(envs::ValidateDemoEpisode(header, e));
  if (m.source_id >= 0 && m.episode >= 0) e.set_origin(DemoOrigin(m.source_id, m.episode));
  return e;
}

void DropCounter::Drop(const std::string& source, const Status& why) {
  ++total_;
  // Bounded: a stranger naming a new source in every sample does not grow the map.
  const std::string key =
      by_source_.count(source) || by_source_.size() < kMaxSources ? source : std::string(kOtherSources);
  if (by_source_[key]++ == 0) {
    LOG_WARN("dropped a {} sample from {}: {} (further drops from this source are only counted)",
             what_, source, why.message());
  }
}

MetricsMessage::MetricsMessage(const std::string& role, const std::string& id)
    : role_(role), source_(role + "/" + id) {}

MetricsMessage& MetricsMessage::Set(const std::string& name, double value) {
  for (auto& v : values_) {
    if (name.compare(0, sizeof(v.name) - 1, v.name) == 0 && strlen(v.name) == std::min(name.size(), sizeof(v.name) - 1)) {
      v.value = value;
      return *this;
    }
  }
  mixture_msg_Metric m{};
  SetString(m.name, name);
  m.value = value;
  values_.push_back(m);
  return *this;
}

const mixture_msg_Metrics& MetricsMessage::Build(int64_t step) {
  std::memset(&msg_, 0, sizeof(msg_));
  SetString(msg_.source, source_);
  SetString(msg_.role, role_);
  msg_.wall_ns = NowNs();
  msg_.step = step;
  msg_.values._buffer = values_.data();
  msg_.values._length = msg_.values._maximum = static_cast<uint32_t>(values_.size());
  msg_.values._release = false;
  return msg_;
}

std::map<std::string, double> MetricValues(const mixture_msg_Metrics& m) {
  std::map<std::string, double> out;
  for (uint32_t i = 0; i < m.values._length; ++i) {
    out[Bounded(m.values._buffer[i].name, sizeof(m.values._buffer[i].name))] = m.values._buffer[i].value;
  }
  return out;
}

}  // namespace mixture::dds
