// Helpers shared by the learner tests: env specs and random team inputs.
#pragma once

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "core/env_spec.h"
#include "core/team_layout.h"

namespace mixture::learner::test_util {

inline std::shared_ptr<const core::EnvSpec> Spec(const std::string& preset) {
  auto spec = core::MakeEnvSpec(preset);
  EXPECT_TRUE(spec.ok()) << spec.status().ToString();
  return *spec;
}

inline std::vector<int64_t> With(std::vector<int64_t> leading, int64_t last) {
  leading.push_back(last);
  return leading;
}

// Observations in [0, 1): [leading..., F].
inline torch::Tensor RandomObs(const core::TeamLayout& layout, const std::vector<int64_t>& leading) {
  return torch::rand(With(leading, layout.team_obs_size()));
}

struct TeamActions {
  torch::Tensor actions;   // [leading..., N] int64
  torch::Tensor messages;  // [leading..., N] int64 or undefined
};

inline TeamActions RandomActions(const core::TeamLayout& layout, const std::vector<int64_t>& leading) {
  std::vector<torch::Tensor> actions, messages;
  for (int c = 0; c < layout.num_classes(); ++c) {
    const core::ClassLayout& cl = layout.cls(c);
    actions.push_back(torch::randint(cl.num_actions, With(leading, cl.count), torch::kLong));
    if (layout.comm_size() > 0) {
      messages.push_back(torch::randint(layout.comm_size(), With(leading, cl.count), torch::kLong));
    }
  }
  TeamActions out;
  out.actions = torch::cat(actions, -1);
  if (!messages.empty()) out.messages = torch::cat(messages, -1);
  return out;
}

// Permutes agent dimension `dim` of x by env-index permutation `perm` (out[k] = x[perm[k]]).
inline torch::Tensor PermuteAgents(const torch::Tensor& x, int64_t dim,
                                   const std::vector<int64_t>& perm) {
  return x.index_select(dim, torch::tensor(perm, torch::kLong));
}

// Permutes the agents of a team observation [..., F] (agents of one class only may swap).
inline torch::Tensor PermuteObs(const core::TeamLayout& layout, const torch::Tensor& obs,
                                const std::vector<int64_t>& perm) {
  std::vector<int64_t> index;
  for (int i = 0; i < layout.num_agents(); ++i) {
    for (int k = 0; k < layout.obs_size(perm[i]); ++k)
      index.push_back(layout.obs_offset(perm[i]) + k);
  }
  return obs.index_select(-1, torch::tensor(index, torch::kLong));
}

}  // namespace mixture::learner::test_util
