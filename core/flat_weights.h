// Flat weights: every tensor of a model as one float vector in a fixed order, with the 64-bit
// hash of the layout (names and shapes) so that a receiver can check that the weights fit its
// model before copying. No LibTorch here: model/module_weights.h converts modules, and
// core/policy_layout.h computes a policy's layout from its config.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace mixture::core {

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

// FNV-1a over names and shapes.
uint64_t LayoutHash(const std::vector<TensorLayout>& layout);

}  // namespace mixture::core
