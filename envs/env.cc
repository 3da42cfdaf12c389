#include "envs/env.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "common/logging.h"
#include "envs/fire_commander.h"
#include "envs/predator_prey.h"

namespace mixture::envs {

Env::Env(std::shared_ptr<const core::EnvSpec> spec)
    : spec_(std::move(spec)),
      m_(spec_->map_size),
      v_(spec_->vision),
      pos_(spec_->num_agents()),
      agent_channel_(spec_->agent_class),
      padded_(m_ + 2 * v_),
      grid_(static_cast<size_t>(spec_->channels) * padded_ * padded_, 0),
      scratch_cells_(static_cast<size_t>(m_) * m_) {
  if (v_ > 0) {
    uint8_t* border = grid_.data() + static_cast<size_t>(spec_->channels - 1) * padded_ * padded_;
    for (int y = 0; y < padded_; ++y) {
      for (int x = 0; x < padded_; ++x) {
        const bool inside = x >= v_ && y >= v_ && x < v_ + m_ && y < v_ + m_;
        border[y * padded_ + x] = inside ? 0 : 1;
      }
    }
  }
}

void Env::ClearLayer(int channel) {
  std::memset(grid_.data() + static_cast<size_t>(channel) * padded_ * padded_, 0,
              static_cast<size_t>(padded_) * padded_);
}

void Env::PlaceAgents(const Cell* cells) {
  for (int c = 0; c < spec_->num_classes(); ++c) ClearLayer(c);
  for (int i = 0; i < spec_->num_agents(); ++i) {
    pos_[i] = cells[i];
    ++Layer(agent_channel_[i], cells[i].x, cells[i].y);
  }
}

void Env::SetAgentPositions(const std::vector<Cell>& cells) {
  MIXTURE_CHECK(static_cast<int>(cells.size()) == spec_->num_agents());
  for (const Cell& c : cells) MIXTURE_CHECK(InBounds(c.x, c.y));
  PlaceAgents(cells.data());
}

void Env::Move(int i, int32_t action) {
  if (action < 0 || action > 3) return;
  const int nx = pos_[i].x + kDx[action];
  const int ny = pos_[i].y + kDy[action];
  if (!InBounds(nx, ny)) return;
  --Layer(agent_channel_[i], pos_[i].x, pos_[i].y);
  pos_[i] = {nx, ny};
  ++Layer(agent_channel_[i], nx, ny);
}

void Env::DrawDistinctCells(int count, Cell* out) {
  // Partial Fisher-Yates over all cells: uniform without replacement.
  const int n = m_ * m_;
  for (int k = 0; k < n; ++k) scratch_cells_[k] = k;
  for (int k = 0; k < count; ++k) {
    const int j = k + static_cast<int>(rng_.UniformInt(static_cast<uint32_t>(n - k)));
    std::swap(scratch_cells_[k], scratch_cells_[j]);
    out[k] = {scratch_cells_[k] % m_, scratch_cells_[k] / m_};
  }
}

void Env::Observe(float* out) const {
  // pos = 2c/(m-1) - 1 computed in double and rounded once, as the reference does.
  auto coord = [this](int c) {
    return m_ > 1 ? static_cast<float>(static_cast<double>(c) / (m_ - 1) * 2.0 - 1.0) : 0.0f;
  };
  const int window = 2 * v_ + 1;
  const int channels = spec_->channels;
  const size_t layer = static_cast<size_t>(padded_) * padded_;
  for (int i = 0; i < spec_->num_agents(); ++i) {
    const Cell p = pos_[i];
    *out++ = coord(p.x);
    *out++ = coord(p.y);
    if (spec_->class_of(i).blind) continue;
    for (int c = 0; c < channels; ++c) {
      const uint8_t* base = grid_.data() + c * layer;
      for (int wy = 0; wy < window; ++wy) {
        const uint8_t* row = base + (p.y + wy) * padded_ + p.x;
        for (int wx = 0; wx < window; ++wx) *out++ = row[wx] != 0 ? 1.0f : 0.0f;
      }
    }
  }
}

std::unique_ptr<Env> MakeEnv(std::shared_ptr<const core::EnvSpec> spec) {
  switch (spec->domain) {
    case core::Domain::kPredatorPrey:
      return std::make_unique<PredatorPrey>(std::move(spec));
    case core::Domain::kPredatorCapture:
      return std::make_unique<PredatorCapture>(std::move(spec));
    case core::Domain::kFireCommander:
      return std::make_unique<FireCommander>(std::move(spec));
    case core::Domain::kSimpleFireCommander:
      return std::make_unique<SimpleFireCommander>(std::move(spec));
  }
  return nullptr;
}

double FireSpreadFactor(double u) {
  const double lb = 0.936 * std::exp(0.2566 * u) + 0.461 * std::exp(-0.1548 * u) - 0.397;
  const double s = std::sqrt(std::fabs(lb * lb - 1.0));
  if (lb - s == 0.0) return 0.0;
  const double hb = (lb + s) / (lb - s);
  return 0.5 * (1.0 - 1.0 / hb);
}

}  // namespace mixture::envs
