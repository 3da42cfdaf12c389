// EnvSpec: the immutable description of an environment preset — agent classes with counts,
// observation and action sizes, map, vision, cap — separate from any episode state.
// Built once by MakeEnvSpec and shared (read-only, thread-safe) by every env copy.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "common/status.h"

namespace mixture::core {

enum class Domain { kPredatorPrey, kPredatorCapture, kFireCommander, kSimpleFireCommander };

// Number of discrete messages of the communication wrapper used in every experiment (§2.7).
inline constexpr int kCommSize = 26;

// Upper bound of an episode cap (a preset's, an EnvOptions override's, a demo header's).
inline constexpr int kMaxEpisodeSteps = 100000;

// Every observation value lies in [-kObsLimit, kObsLimit]: positions are 2c/(m-1) - 1 and
// vision cells 0 or 1 (envs/env.cc Observe). Demonstration files are checked against it.
inline constexpr float kObsLimit = 1.0f;

struct AgentClass {
  std::string name;     // "predator", "capture", "perception" or "action"
  int count = 0;        // agents of this class
  int obs_size = 0;     // flat observation size without communication
  int num_actions = 0;  // environment actions (5, or 6 with the interact action)
  bool blind = false;   // observes only its own position
};

struct EnvSpec {
  std::string preset;
  Domain domain = Domain::kPredatorPrey;
  int map_size = 0;
  int vision = 0;
  int max_steps = 0;
  int n_fires = 0;      // FireCommander / SimpleFireCommander initial fires
  int fire_period = 0;  // SimpleFireCommander front period (0 = static fires)
  int channels = 0;     // vision channels, the last one is "outside the map"
  std::vector<AgentClass> classes;  // environment order (PP: predator; PCP: predator, capture;
                                    // FC: perception, action)

  // Derived per agent, environment order.
  std::vector<int> agent_class;          // class index
  std::vector<std::string> agent_ids;    // "predator0", "capture0", ...
  std::vector<int> obs_offset;           // offset in the team observation (no comm)
  std::vector<int> sorted_agents;        // env indices in lexicographic id order (models' order)
  int total_obs_size = 0;                // sum of obs sizes (no comm)

  int num_agents() const { return static_cast<int>(agent_class.size()); }
  int num_classes() const { return static_cast<int>(classes.size()); }
  const AgentClass& class_of(int agent) const { return classes[agent_class[agent]]; }
  int obs_size(int agent) const { return class_of(agent).obs_size; }
  int num_actions(int agent) const { return class_of(agent).num_actions; }
  // Observation size with the discrete comm wrapper of `comm_size` symbols.
  int comm_obs_size(int agent, int comm_size) const {
    return obs_size(agent) + comm_size * (num_agents() - 1);
  }
  // Total team observation size with `comm_size` symbols (0 = no comm).
  int team_obs_size(int comm_size) const {
    return total_obs_size + comm_size * num_agents() * (num_agents() - 1);
  }
};

// Overrides applied on top of a preset.
struct EnvOptions {
  int n_fires = 0;    // 0 = preset default (1)
  int max_steps = 0;  // 0 = preset cap
};

// Names accepted by MakeEnvSpec, in documentation order.
const std::vector<std::string>& PresetNames();

// Builds the spec of `preset`; unknown names and bad overrides give InvalidArgument.
StatusOr<std::shared_ptr<const EnvSpec>> MakeEnvSpec(const std::string& preset,
                                                     const EnvOptions& options = {});

// For each receiver (env order), the senders whose messages fill its comm slots, in the
// wrapper's sorted slot-name order (§2.7): classes by name, then env order, skipping itself.
std::vector<std::vector<int>> CommSlotSenders(const EnvSpec& spec);

}  // namespace mixture::core
