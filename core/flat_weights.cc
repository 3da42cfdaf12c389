#include "core/flat_weights.h"

namespace mixture::core {

int64_t TensorLayout::numel() const {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  return n;
}

uint64_t LayoutHash(const std::vector<TensorLayout>& layout) {
  uint64_t h = 0xcbf29ce484222325ull;
  auto mix = [&h](const void* data, size_t size) {
    const auto* bytes = static_cast<const unsigned char*>(data);
    for (size_t k = 0; k < size; ++k) h = (h ^ bytes[k]) * 0x100000001b3ull;
  };
  for (const TensorLayout& t : layout) {
    mix(t.name.data(), t.name.size() + 1);  // include the terminating NUL as a separator
    const int64_t rank = static_cast<int64_t>(t.shape.size());
    mix(&rank, sizeof(rank));
    mix(t.shape.data(), t.shape.size() * sizeof(int64_t));
  }
  return h;
}

}  // namespace mixture::core
