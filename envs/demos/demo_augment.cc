#include "envs/demos/demo_augment.h"

#include <string>
#include <utility>

#include "envs/heuristics/heuristic.h"

namespace mixture::envs {
namespace {

float EncodeCoord(int c, int m) {
  return m > 1 ? static_cast<float>(static_cast<double>(c) / (m - 1) * 2.0 - 1.0) : 0.0f;
}

// Rewrites one agent's observation (pos, then channels x window x window) under symmetry s.
Status TransformAgentObs(const core::EnvSpec& spec, int agent, const float* in, float* out, int s) {
  const int m = spec.map_size;
  const Cell c{DecodeCoord(in[0], m), DecodeCoord(in[1], m)};
  if (c.x < 0 || c.y < 0 || c.x >= m || c.y >= m || EncodeCoord(c.x, m) != in[0] ||
      EncodeCoord(c.y, m) != in[1]) {
    return InvalidArgumentError("agent " + spec.agent_ids[agent] + ": position (" +
                                std::to_string(in[0]) + ", " + std::to_string(in[1]) +
                                ") is not a cell of the map");
  }
  const Cell t = TransformCell(c, m, s);
  out[0] = EncodeCoord(t.x, m);
  out[1] = EncodeCoord(t.y, m);
  if (spec.class_of(agent).blind) return Status::Ok();
  const int w = 2 * spec.vision + 1;
  for (int ch = 0; ch < spec.channels; ++ch) {
    const float* src = in + 2 + ch * w * w;
    float* dst = out + 2 + ch * w * w;
    for (int wy = 0; wy < w; ++wy) {
      for (int wx = 0; wx < w; ++wx) {
        const Cell d = TransformCell({wx, wy}, w, s);
        dst[d.y * w + d.x] = src[wy * w + wx];
      }
    }
  }
  return Status::Ok();
}

}  // namespace

Cell TransformCell(Cell c, int m, int s) {
  if (s & 1) std::swap(c.x, c.y);
  if (s & 2) c.x = m - 1 - c.x;
  if (s & 4) c.y = m - 1 - c.y;
  return c;
}

int32_t TransformAction(int32_t a, int s) {
  if (a < kUp || a > kLeft) return a;
  int dx = kDx[a], dy = kDy[a];
  if (s & 1) std::swap(dx, dy);
  if (s & 2) dx = -dx;
  if (s & 4) dy = -dy;
  for (int32_t b = kUp; b <= kLeft; ++b) {
    if (kDx[b] == dx && kDy[b] == dy) return b;
  }
  return a;  // unreachable: the four moves are closed under D4
}

StatusOr<proto::DemoEpisode> TransformEpisode(const core::EnvSpec& spec, const proto::DemoEpisode& episode,
                                              int s) {
  if (s < 0 || s >= kNumSymmetries) return InvalidArgumentError("symmetry must be in [0, 8)");
  proto::DemoEpisode out = episode;
  out.clear_origin();
  const int n = spec.num_agents();
  for (int t = 0; t < episode.length(); ++t) {
    const float* in = episode.obs().data() + static_cast<int64_t>(t) * spec.total_obs_size;
    float* dst = out.mutable_obs()->mutable_data() + static_cast<int64_t>(t) * spec.total_obs_size;
    for (int i = 0; i < n; ++i) {
      Status st = TransformAgentObs(spec, i, in + spec.obs_offset[i], dst + spec.obs_offset[i], s);
      if (!st.ok()) return InvalidArgumentError("step " + std::to_string(t) + ": " + st.message());
    }
    for (int i = 0; i < n; ++i) {
      const int k = t * n + i;
      out.set_actions(k, TransformAction(episode.actions(k), s));
    }
  }
  return out;
}

StatusOr<std::vector<proto::DemoEpisode>> AugmentWithSymmetries(
    const core::EnvSpec& spec, const std::vector<proto::DemoEpisode>& episodes) {
  std::vector<proto::DemoEpisode> out;
  out.reserve(episodes.size() * kNumSymmetries);
  for (int s = 0; s < kNumSymmetries; ++s) {
    for (size_t k = 0; k < episodes.size(); ++k) {
      auto e = TransformEpisode(spec, episodes[k], s);
      if (!e.ok()) {
        return InvalidArgumentError("episode " + std::to_string(k) + ": " + e.status().message());
      }
      out.push_back(std::move(*e));
    }
  }
  return out;
}

}  // namespace mixture::envs
