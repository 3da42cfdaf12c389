#include "core/trajectory.h"

namespace mixture::core {

std::vector<int32_t> SegmentStarts(const std::vector<uint8_t>& terminals, int segment_length) {
  std::vector<int32_t> starts;
  int32_t last = 0;
  for (int32_t t = 0; t < static_cast<int32_t>(terminals.size()); ++t) {
    const bool episode_start = t == 0 || terminals[t - 1] != 0;
    if (episode_start || t >= last + segment_length) {
      starts.push_back(t);
      last = t;
    }
  }
  return starts;
}

}  // namespace mixture::core
