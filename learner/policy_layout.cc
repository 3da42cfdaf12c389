#include "learner/policy_layout.h"

#include <torch/torch.h>

#include "learner/team_policy.h"

namespace mixture::learner {

PolicyLayoutInfo PolicyLayout(const envs::EnvSpec& spec, const ModelConfig& model) {
  TeamPolicy policy(spec, model, 0);
  const auto layout = ModuleLayout(policy);
  PolicyLayoutInfo info;
  info.layout_hash = LayoutHash(layout);
  for (const auto& t : layout) info.num_values += t.numel();
  return info;
}

}  // namespace mixture::learner
