// The policy's flat-weight layout for a preset and model, without building a Learner (used by
// processes that only check or size weights: replay, actors before their first weights).
#pragma once

#include <cstdint>

#include "envs/env_spec.h"
#include "learner/flat_weights.h"
#include "learner/model_config.h"

namespace mixture::learner {

struct PolicyLayoutInfo {
  uint64_t layout_hash = 0;
  int64_t num_values = 0;
};

PolicyLayoutInfo PolicyLayout(const envs::EnvSpec& spec, const ModelConfig& model);

}  // namespace mixture::learner
