// TeamLayout: where each agent's observation, logits and one-hot action live in the flat team
// vectors the models consume, and how agents group into classes. WithinClassPermuter draws the
// within-class random orders of §1.2. No torch; TeamLayout is immutable and thread-safe,
// WithinClassPermuter owns an Rng and is not.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "common/rng.h"
#include "core/env_spec.h"

namespace mixture::core {

// One agent class. Its agents are contiguous in environment order, so per-class blocks of the
// team vectors are contiguous too (class-major, agents in env order inside).
struct ClassLayout {
  std::string name;
  int first_agent = 0;   // env index of the class's first agent
  int count = 0;         // n_c
  int obs_size = 0;      // per agent, including the comm slots when comm_size > 0
  int obs_offset = 0;    // of the first agent in the team observation
  int num_actions = 0;   // environment actions
  int num_logits = 0;    // A_c = comm_size + num_actions
  int logit_offset = 0;  // of the first agent in the team logits / one-hot vector
};

class TeamLayout {
 public:
  // `comm_size` 0 = no comm wrapper. Aborts if a class's agents are not contiguous.
  TeamLayout(const core::EnvSpec& spec, int comm_size);

  int num_agents() const { return static_cast<int>(agent_class_.size()); }
  int num_classes() const { return static_cast<int>(classes_.size()); }
  int comm_size() const { return comm_size_; }
  int team_obs_size() const { return team_obs_size_; }  // F: floats per team observation
  int team_logits() const { return team_logits_; }      // sum of A_i over agents
  const ClassLayout& cls(int c) const { return classes_[c]; }
  int agent_class(int agent) const { return agent_class_[agent]; }
  int obs_size(int agent) const { return cls(agent_class(agent)).obs_size; }
  int obs_offset(int agent) const;
  int num_logits(int agent) const { return cls(agent_class(agent)).num_logits; }
  int logit_offset(int agent) const;
  // Env indices in lexicographic id order (the models' "sorted order").
  const std::vector<int>& sorted_agents() const { return sorted_agents_; }

 private:
  int comm_size_;
  int team_obs_size_ = 0;
  int team_logits_ = 0;
  std::vector<ClassLayout> classes_;
  std::vector<int> agent_class_;
  std::vector<int> sorted_agents_;
};

// Draws copies of the sorted agent order in which each class's agents are randomly permuted
// among that class's slots (class blocks stay in place), fresh at every call (§1.2). With
// `enabled` false it always returns the sorted order.
class WithinClassPermuter {
 public:
  WithinClassPermuter(const TeamLayout& layout, bool enabled, uint64_t seed);

  void Seed(uint64_t seed) { rng_.Seed(seed); }
  // All agents (env indices), permuted sorted order.
  std::vector<int> Draw();
  // Draw() with `agent` removed.
  std::vector<int> DrawOthers(int agent);

 private:
  bool enabled_;
  std::vector<int> sorted_;
  std::vector<std::vector<int>> class_slots_;  // positions in sorted_ of each class's agents
  Rng rng_;
};

}  // namespace mixture::core
