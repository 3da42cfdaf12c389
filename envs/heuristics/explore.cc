#include "envs/heuristics/explore.h"

#include <algorithm>
#include <cstdlib>
#include <tuple>

#include "envs/heuristics/hungarian.h"

namespace mixture::envs {
namespace {
constexpr int kTrials = 10;
}  // namespace

int32_t DirectionTo(Cell from, Cell to) {
  const int dx = to.x - from.x;
  const int dy = to.y - from.y;
  if (std::abs(dx) >= std::abs(dy)) {
    if (dx > 0) return kRight;
    if (dx < 0) return kLeft;
    return kStay;
  }
  return dy > 0 ? kDown : kUp;
}

void MarkWindow(Cell center, int v, int m, std::vector<uint8_t>* mask) {
  for (int y = std::max(0, center.y - v); y <= std::min(m - 1, center.y + v); ++y) {
    for (int x = std::max(0, center.x - v); x <= std::min(m - 1, center.x + v); ++x) {
      (*mask)[y * m + x] = 1;
    }
  }
}

bool Explorer::Score::operator<(const Score& o) const {
  return std::tie(in_bounds, weight, neg_dist, random) <
         std::tie(o.in_bounds, o.weight, o.neg_dist, o.random);
}

Explorer::Score& Explorer::Score::operator+=(const Score& o) {
  in_bounds += o.in_bounds;
  weight += o.weight;
  neg_dist += o.neg_dist;
  random += o.random;
  return *this;
}

Explorer::Explorer(int map_size)
    : m_(map_size), value_(m_ * m_), weights_(m_ * m_), revealed_(m_ * m_) {
  ties_.reserve(m_ * m_);
}

void Explorer::Explore(int v, const std::vector<Cell>& units, const std::vector<uint8_t>& seen,
                       uint64_t seed, int32_t* actions) {
  const int n = static_cast<int>(units.size());
  if (n == 0) return;
  Rng rng(seed);
  BuildValueMap(v, seen);
  ChooseTargets(v, n, rng);
  AssignTargets(units);
  BuildWeights(seen);
  Score best;
  for (int trial = 0; trial < kTrials; ++trial) {
    const Score total = RunTrial(v, units, rng);
    if (trial == 0 || best < total) {  // strictly larger replaces
      best = total;
      std::copy(trial_actions_.begin(), trial_actions_.end(), actions);
    }
  }
}

int Explorer::UnseenNeighbours(const std::vector<uint8_t>& seen, int x, int y) const {
  int count = 0;
  for (int d = 0; d < 4; ++d) {
    const int nx = x + kDx[d];
    const int ny = y + kDy[d];
    if (nx >= 0 && ny >= 0 && nx < m_ && ny < m_ && !seen[ny * m_ + nx]) ++count;
  }
  return count;
}

void Explorer::BuildValueMap(int v, const std::vector<uint8_t>& seen) {
  for (int y = 0; y < m_; ++y) {
    for (int x = 0; x < m_; ++x) {
      int unseen = 0;
      for (int wy = std::max(0, y - v); wy <= std::min(m_ - 1, y + v); ++wy) {
        for (int wx = std::max(0, x - v); wx <= std::min(m_ - 1, x + v); ++wx) {
          unseen += seen[wy * m_ + wx] ? 0 : 1;
        }
      }
      value_[y * m_ + x] = 10 * unseen - UnseenNeighbours(seen, x, y);
    }
  }
}

void Explorer::ChooseTargets(int v, int n, Rng& rng) {
  targets_.clear();
  for (int k = 0; k < n; ++k) {
    const int best = *std::max_element(value_.begin(), value_.end());
    ties_.clear();
    for (int c = 0; c < m_ * m_; ++c) {
      if (value_[c] == best) ties_.push_back(c);
    }
    const int c = ties_[rng.UniformInt(static_cast<uint32_t>(ties_.size()))];
    const Cell target{c % m_, c / m_};
    targets_.push_back(target);
    for (int y = std::max(0, target.y - v); y <= std::min(m_ - 1, target.y + v); ++y) {
      for (int x = std::max(0, target.x - v); x <= std::min(m_ - 1, target.x + v); ++x) {
        value_[y * m_ + x] -= 10;
      }
    }
  }
}

void Explorer::AssignTargets(const std::vector<Cell>& units) {
  const int n = static_cast<int>(units.size());
  cost_.resize(static_cast<size_t>(n) * n);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) cost_[i * n + j] = Manhattan(units[i], targets_[j]);
  }
  const std::vector<int> match = MinCostAssignment(cost_, n, n);
  unit_targets_.resize(n);
  for (int i = 0; i < n; ++i) unit_targets_[i] = targets_[match[i]];
}

void Explorer::BuildWeights(const std::vector<uint8_t>& seen) {
  for (int y = 0; y < m_; ++y) {
    for (int x = 0; x < m_; ++x) {
      const int w = (seen[y * m_ + x] ? 0 : 10) - UnseenNeighbours(seen, x, y);
      weights_[y * m_ + x] = std::max(0, w);
    }
  }
}

int Explorer::NewWeight(Cell c, int v) const {
  int sum = 0;
  for (int y = std::max(0, c.y - v); y <= std::min(m_ - 1, c.y + v); ++y) {
    for (int x = std::max(0, c.x - v); x <= std::min(m_ - 1, c.x + v); ++x) {
      if (!revealed_[y * m_ + x]) sum += weights_[y * m_ + x];
    }
  }
  return sum;
}

Explorer::Score Explorer::RunTrial(int v, const std::vector<Cell>& units, Rng& rng) {
  const int n = static_cast<int>(units.size());
  order_.resize(n);
  for (int i = 0; i < n; ++i) order_[i] = i;
  for (int i = n - 1; i > 0; --i) {
    std::swap(order_[i], order_[rng.UniformInt(static_cast<uint32_t>(i + 1))]);
  }
  std::fill(revealed_.begin(), revealed_.end(), 0);
  trial_actions_.resize(n);
  Score total;
  for (const int u : order_) {
    Score best;
    Cell best_dest;
    for (int d = 0; d < 4; ++d) {
      const Cell dest{units[u].x + kDx[d], units[u].y + kDy[d]};
      Score s;
      s.in_bounds = dest.x >= 0 && dest.y >= 0 && dest.x < m_ && dest.y < m_;
      s.weight = NewWeight(dest, v);
      s.neg_dist = -Manhattan(dest, unit_targets_[u]);
      s.random = rng.Uniform();
      if (d == 0 || best < s) {
        best = s;
        best_dest = dest;
        trial_actions_[u] = d;
      }
    }
    MarkWindow(best_dest, v, m_, &revealed_);
    total += best;
  }
  return total;
}

}  // namespace mixture::envs
