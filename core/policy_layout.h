// A team policy's flat-weight layout (names and shapes of every tensor, in flattening order)
// computed from the preset and the model config by arithmetic, without building the LibTorch
// module: the replay and the actors check and size weights with it. model::ModuleLayout of a
// model::TeamPolicy gives the same list (tests/model/policy_layout_test.cc checks every method,
// preset and communication variant).
#pragma once

#include <cstdint>
#include <vector>

#include "core/env_spec.h"
#include "core/flat_weights.h"
#include "core/model_config.h"

namespace mixture::core {

struct PolicyLayoutInfo {
  uint64_t layout_hash = 0;
  int64_t num_values = 0;
};

// Every parameter of the policy in registration order: per class (env order) the encoder,
// GRU and head; the attention communication and its LayerNorm (if comm_layer_norm); the MIM
// reverse model.
std::vector<TensorLayout> PolicyTensors(const EnvSpec& spec, const ModelConfig& model);

PolicyLayoutInfo PolicyLayout(const EnvSpec& spec, const ModelConfig& model);

}  // namespace mixture::core
