#include "core/env_spec.h"

#include <algorithm>
#include <numeric>
#include <string>

namespace mixture::core {
namespace {

struct Preset {
  const char* name;
  Domain domain;
  int map_size;
  int n_a;  // vision class count
  int n_b;  // blind class count (0 for PP)
  int vision;
  int max_steps;
  int fire_period;
};

constexpr Preset kPresets[] = {
    {"pp_easy", Domain::kPredatorPrey, 5, 3, 0, 0, 20, 0},
    {"pp_medium", Domain::kPredatorPrey, 10, 6, 0, 1, 80, 0},
    {"pp_hard", Domain::kPredatorPrey, 20, 10, 0, 2, 80, 0},
    {"pcp_easy", Domain::kPredatorCapture, 5, 2, 1, 0, 40, 0},
    {"pcp_medium", Domain::kPredatorCapture, 10, 3, 3, 1, 80, 0},
    {"pcp_hard", Domain::kPredatorCapture, 20, 6, 4, 2, 80, 0},
    {"fc_easy", Domain::kFireCommander, 5, 2, 1, 1, 80, 0},
    {"fc_medium", Domain::kFireCommander, 10, 3, 3, 1, 80, 0},
    {"fc_hard", Domain::kFireCommander, 20, 6, 4, 2, 80, 0},
    {"sfc_easy", Domain::kSimpleFireCommander, 8, 3, 2, 1, 80, 12},
    {"sfc_medium", Domain::kSimpleFireCommander, 10, 2, 2, 1, 80, 12},
    {"sfc_hard", Domain::kSimpleFireCommander, 20, 4, 5, 2, 80, 12},
};

void AddClass(EnvSpec& spec, const char* name, int count, bool blind, int num_actions) {
  if (count == 0) return;
  const int window = 2 * spec.vision + 1;
  AgentClass c;
  c.name = name;
  c.count = count;
  c.blind = blind;
  c.num_actions = num_actions;
  c.obs_size = blind ? 2 : 2 + spec.channels * window * window;
  spec.classes.push_back(c);
}

void DeriveAgents(EnvSpec& spec) {
  for (int c = 0; c < spec.num_classes(); ++c) {
    for (int k = 0; k < spec.classes[c].count; ++k) {
      spec.agent_class.push_back(c);
      spec.agent_ids.push_back(spec.classes[c].name + std::to_string(k));
      spec.obs_offset.push_back(spec.total_obs_size);
      spec.total_obs_size += spec.classes[c].obs_size;
    }
  }
  spec.sorted_agents.resize(spec.agent_ids.size());
  std::iota(spec.sorted_agents.begin(), spec.sorted_agents.end(), 0);
  std::sort(spec.sorted_agents.begin(), spec.sorted_agents.end(),
            [&](int a, int b) { return spec.agent_ids[a] < spec.agent_ids[b]; });
}

}  // namespace

const std::vector<std::string>& PresetNames() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> out;
    for (const Preset& p : kPresets) out.emplace_back(p.name);
    return out;
  }();
  return names;
}

StatusOr<std::shared_ptr<const EnvSpec>> MakeEnvSpec(const std::string& preset,
                                                     const EnvOptions& options) {
  const Preset* found = nullptr;
  for (const Preset& p : kPresets) {
    if (preset == p.name) found = &p;
  }
  if (found == nullptr) {
    std::string all;
    for (const auto& n : PresetNames()) all += (all.empty() ? "" : " ") + n;
    return InvalidArgumentError("unknown env preset '" + preset + "' (one of: " + all + ")");
  }
  if (options.n_fires < 0) return InvalidArgumentError("n_fires must be >= 0");
  if (options.max_steps < 0 || options.max_steps > kMaxEpisodeSteps) {
    return InvalidArgumentError("max_steps must be in [0, " + std::to_string(kMaxEpisodeSteps) + "]");
  }
  auto spec = std::make_shared<EnvSpec>();
  spec->preset = found->name;
  spec->domain = found->domain;
  spec->map_size = found->map_size;
  spec->vision = found->vision;
  spec->max_steps = options.max_steps > 0 ? options.max_steps : found->max_steps;
  spec->fire_period = found->fire_period;
  const bool fire = found->domain == Domain::kFireCommander ||
                    found->domain == Domain::kSimpleFireCommander;
  if (!fire && options.n_fires > 0) {
    return InvalidArgumentError("n_fires applies to FireCommander presets only, not " + preset);
  }
  spec->n_fires = fire ? std::max(1, options.n_fires) : 0;
  const int agents = found->n_a + found->n_b;
  if (spec->n_fires + agents > spec->map_size * spec->map_size) {
    return InvalidArgumentError("n_fires " + std::to_string(spec->n_fires) + " does not fit on a " +
                                std::to_string(spec->map_size) + "x" +
                                std::to_string(spec->map_size) + " map with the agents");
  }
  switch (found->domain) {
    case Domain::kPredatorPrey:
      spec->channels = 3;  // predators, prey, outside
      AddClass(*spec, "predator", found->n_a, false, 5);
      break;
    case Domain::kPredatorCapture:
      spec->channels = 4;  // predators, capture agents, prey, outside
      AddClass(*spec, "predator", found->n_a, false, 5);
      AddClass(*spec, "capture", found->n_b, true, 6);
      break;
    case Domain::kFireCommander:
    case Domain::kSimpleFireCommander:
      spec->channels = 4;  // perception, action, burning cells, outside
      AddClass(*spec, "perception", found->n_a, false, 5);
      AddClass(*spec, "action", found->n_b, true, 6);
      break;
  }
  DeriveAgents(*spec);
  return std::shared_ptr<const EnvSpec>(std::move(spec));
}

std::vector<std::vector<int>> CommSlotSenders(const EnvSpec& spec) {
  std::vector<int> class_order(spec.num_classes());
  std::iota(class_order.begin(), class_order.end(), 0);
  std::sort(class_order.begin(), class_order.end(),
            [&](int a, int b) { return spec.classes[a].name < spec.classes[b].name; });
  std::vector<std::vector<int>> senders(spec.num_agents());
  for (int i = 0; i < spec.num_agents(); ++i) {
    for (int c : class_order) {
      for (int j = 0; j < spec.num_agents(); ++j) {
        if (j != i && spec.agent_class[j] == c) senders[i].push_back(j);
      }
    }
  }
  return senders;
}

}  // namespace mixture::core
