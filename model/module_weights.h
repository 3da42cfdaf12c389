// A LibTorch module's tensors as core::FlatWeights and back: every parameter and buffer in a
// fixed order (named_parameters(), then named_buffers(), both in registration order), with the
// layout's hash (core::LayoutHash) so that a receiver can check that the weights fit its module
// before copying. Round trips are bit-exact. Only float32 tensors are supported. This header
// does not include torch: modules are taken by reference to a forward declaration.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "common/status.h"
#include "core/flat_weights.h"

namespace torch::nn {
class Module;
}  // namespace torch::nn

namespace mixture::model {

// The module's layout in flattening order.
std::vector<core::TensorLayout> ModuleLayout(const torch::nn::Module& module);

// Copies the module's tensors (on any device) into one vector. Aborts on a non-float32 tensor.
core::FlatWeights FlattenModule(const torch::nn::Module& module);

// Copies flat values into `module` (without recording gradients). Fails with InvalidArgument,
// leaving the module untouched, if the hash or the size does not match; when `weights.layout`
// is filled the message names the first tensor that differs.
Status UnflattenModule(const core::FlatWeights& weights, torch::nn::Module& module);
Status UnflattenModule(const float* values, size_t count, uint64_t layout_hash,
                       torch::nn::Module& module);

}  // namespace mixture::model
