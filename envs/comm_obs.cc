#include "envs/comm_obs.h"

#include <algorithm>
#include <vector>

#include "common/logging.h"

namespace mixture::envs {

void BuildCommObservation(const core::EnvSpec& spec, const proto::DemoEpisode& episode, int t,
                          float* out) {
  const int n = spec.num_agents();
  MIXTURE_CHECK(t >= 0 && t < episode.length());
  MIXTURE_CHECK(episode.messages_size() == episode.length() * n);
  MIXTURE_CHECK(episode.obs_size() == episode.length() * spec.total_obs_size);
  const std::vector<std::vector<int>> senders = core::CommSlotSenders(spec);
  const float* base = episode.obs().data() + int64_t{t} * spec.total_obs_size;
  for (int i = 0; i < n; ++i) {
    const int slots = core::kCommSize * (n - 1);
    std::fill_n(out, slots, 0.0f);
    for (int s = 0; s < n - 1; ++s) {
      const int message = t == 0 ? 0 : episode.messages((t - 1) * n + senders[i][s]);
      MIXTURE_CHECK(message >= 0 && message < core::kCommSize);
      out[s * core::kCommSize + message] = 1.0f;
    }
    std::copy_n(base + spec.obs_offset[i], spec.obs_size(i), out + slots);
    out += slots + spec.obs_size(i);
  }
}

}  // namespace mixture::envs
