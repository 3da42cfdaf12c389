// Flat weights: every parameter and buffer of a module copied into one float vector, in a fixed
// order (named_parameters(), then named_buffers(), both in registration order), plus a 64-bit
// hash of the layout (names and shapes) so that a receiver can check that the weights fit its
// module before copying. Round trips are bit-exact. Only float32 tensors are supported.
// This header does not include torch: modules are taken by reference to a forward declaration.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "common/status.h"

namespace torch::nn {
class Module;
}  // namespace torch::nn

namespace mixture::learner {

struct TensorLayout {
  std::string name;  // "p:<parameter name>" or "b:<buffer name>"
  std::vector<int64_t> shape;
  int64_t numel() const;
  bool operator==(const TensorLayout& o) const { return name == o.name && shape == o.shape; }
};

struct FlatWeights {
  std::vector<TensorLayout> layout;  // may be left empty by a sender; only used for messages
  uint64_t layout_hash = 0;
  std::vector<float> values;
};

// The module's layout in flattening order.
std::vector<TensorLayout> ModuleLayout(const torch::nn::Module& module);
// FNV-1a over names and shapes.
uint64_t LayoutHash(const std::vector<TensorLayout>& layout);

// Copies the module's tensors (on any device) into one vector. Aborts on a non-float32 tensor.
FlatWeights FlattenModule(const torch::nn::Module& module);

// Copies flat values into `module` (without recording gradients). Fails with InvalidArgument,
// leaving the module untouched, if the hash or the size does not match; when `weights.layout`
// is filled the message names the first tensor that differs.
Status UnflattenModule(const FlatWeights& weights, torch::nn::Module& module);
Status UnflattenModule(const float* values, size_t count, uint64_t layout_hash,
                       torch::nn::Module& module);

}  // namespace mixture::learner
