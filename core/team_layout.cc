#include "core/team_layout.h"

#include <algorithm>

#include "common/logging.h"

namespace mixture::core {

TeamLayout::TeamLayout(const core::EnvSpec& spec, int comm_size)
    : comm_size_(comm_size), agent_class_(spec.agent_class), sorted_agents_(spec.sorted_agents) {
  MIXTURE_CHECK(comm_size >= 0);
  int agent = 0;
  for (int c = 0; c < spec.num_classes(); ++c) {
    const core::AgentClass& ac = spec.classes[c];
    ClassLayout cl;
    cl.name = ac.name;
    cl.first_agent = agent;
    cl.count = ac.count;
    cl.obs_size = ac.obs_size + comm_size * (spec.num_agents() - 1);
    cl.obs_offset = team_obs_size_;
    cl.num_actions = ac.num_actions;
    cl.num_logits = comm_size + ac.num_actions;
    cl.logit_offset = team_logits_;
    for (int k = 0; k < ac.count; ++k) MIXTURE_CHECK(spec.agent_class[agent + k] == c);
    agent += ac.count;
    team_obs_size_ += cl.count * cl.obs_size;
    team_logits_ += cl.count * cl.num_logits;
    classes_.push_back(cl);
  }
  MIXTURE_CHECK(agent == spec.num_agents());
  MIXTURE_CHECK(team_obs_size_ == spec.team_obs_size(comm_size));
}

int TeamLayout::obs_offset(int agent) const {
  const ClassLayout& c = cls(agent_class(agent));
  return c.obs_offset + (agent - c.first_agent) * c.obs_size;
}

int TeamLayout::logit_offset(int agent) const {
  const ClassLayout& c = cls(agent_class(agent));
  return c.logit_offset + (agent - c.first_agent) * c.num_logits;
}

WithinClassPermuter::WithinClassPermuter(const TeamLayout& layout, bool enabled, uint64_t seed)
    : enabled_(enabled), sorted_(layout.sorted_agents()), rng_(seed) {
  class_slots_.resize(layout.num_classes());
  for (int p = 0; p < static_cast<int>(sorted_.size()); ++p) {
    class_slots_[layout.agent_class(sorted_[p])].push_back(p);
  }
}

std::vector<int> WithinClassPermuter::Draw() {
  std::vector<int> order = sorted_;
  if (!enabled_) return order;
  for (const std::vector<int>& slots : class_slots_) {
    // Fisher-Yates over the class's slots.
    for (int k = static_cast<int>(slots.size()) - 1; k > 0; --k) {
      const int r = static_cast<int>(rng_.UniformInt(static_cast<uint32_t>(k + 1)));
      std::swap(order[slots[k]], order[slots[r]]);
    }
  }
  return order;
}

std::vector<int> WithinClassPermuter::DrawOthers(int agent) {
  std::vector<int> order = Draw();
  order.erase(std::find(order.begin(), order.end(), agent));
  return order;
}

}  // namespace mixture::core
