#include "envs/heuristics/heuristic_fc.h"

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <limits>
#include <vector>

#include "common/logging.h"
#include "common/rng.h"
#include "envs/env.h"
#include "envs/heuristics/hungarian.h"

namespace mixture::envs {
namespace {

constexpr double kPriorBelief = 0.1;
constexpr double kMinUnobservedBelief = 1e-4;
constexpr double kRoundingScale = 1e5;  // unobserved beliefs are rounded to 5 decimals
constexpr double kTieBreakWeight = 1e-6;
constexpr double kTieBreakOffset = 10.0;
constexpr int kMaxJointActions = 100;
constexpr int kFireChannel = 2;
constexpr double kSmoothingSigma = 0.5;
constexpr int kSmoothingRadius = 2;

// Normalised Gaussian taps at distance 0, 1, 2, computed as scipy's _gaussian_kernel1d.
struct SmoothingKernel {
  double w[kSmoothingRadius + 1];
};

const SmoothingKernel& Kernel() {
  static const SmoothingKernel kernel = [] {
    double phi[2 * kSmoothingRadius + 1];
    double sum = 0.0;
    for (int x = -kSmoothingRadius; x <= kSmoothingRadius; ++x) {
      phi[x + kSmoothingRadius] = std::exp(-0.5 / (kSmoothingSigma * kSmoothingSigma) * x * x);
      sum += phi[x + kSmoothingRadius];
    }
    SmoothingKernel k;
    for (int d = 0; d <= kSmoothingRadius; ++d) k.w[d] = phi[kSmoothingRadius + d] / sum;
    return k;
  }();
  return kernel;
}

// Maps an index into [0, n) with scipy's 'reflect' mode (d c b a | a b c d | d c b a).
int Reflect(int i, int n) {
  while (i < 0 || i >= n) i = i < 0 ? -i - 1 : 2 * n - i - 1;
  return i;
}

// One 1-D pass over `count` lines of `len` samples each; sample k of line l sits at
// l * line_stride + k * step. Accumulates in the order of scipy's symmetric correlate1d.
void SmoothLines(const double* in, double* out, int count, int len, int line_stride, int step) {
  const SmoothingKernel& k = Kernel();
  for (int l = 0; l < count; ++l) {
    const double* src = in + static_cast<ptrdiff_t>(l) * line_stride;
    double* dst = out + static_cast<ptrdiff_t>(l) * line_stride;
    auto at = [&](int j) { return src[static_cast<ptrdiff_t>(Reflect(j, len)) * step]; };
    for (int i = 0; i < len; ++i) {
      double acc = at(i) * k.w[0];
      for (int d = kSmoothingRadius; d >= 1; --d) acc += (at(i - d) + at(i + d)) * k.w[d];
      dst[static_cast<ptrdiff_t>(i) * step] = acc;
    }
  }
}

// Separable blur of a row-major grid: axis 0 (along y) into `tmp`, then axis 1 into `out`.
void Smooth(const double* in, int width, int height, double* tmp, double* out) {
  SmoothLines(in, tmp, width, height, 1, width);
  SmoothLines(tmp, out, height, width, width, 1);
}

double BinaryEntropy(double p) {
  if (p <= 0.0 || p >= 1.0) return 0.0;
  return -(p * std::log(p) + (1.0 - p) * std::log(1.0 - p));
}

int Manhattan(Cell a, Cell b) { return std::abs(a.x - b.x) + std::abs(a.y - b.y); }

// §1.1 direction_to: horizontal first on ties, stay when on the target.
int32_t DirectionTo(Cell from, Cell to) {
  const int dx = to.x - from.x;
  const int dy = to.y - from.y;
  if (std::abs(dx) >= std::abs(dy)) return dx > 0 ? kRight : (dx < 0 ? kLeft : kStay);
  return dy > 0 ? kDown : kUp;
}

// The §4.3 expert. Owns the per-episode belief map, the RNG used to sample joint
// perception actions, and scratch buffers reused every step. Not thread-safe.
class FireCommanderHeuristic : public Heuristic {
 public:
  explicit FireCommanderHeuristic(std::shared_ptr<const core::EnvSpec> spec);
  void Reset(uint64_t seed) override;
  void Act(const float* obs, int32_t* actions) override;

 private:
  bool InMap(Cell c) const { return c.x >= 0 && c.y >= 0 && c.x < m_ && c.y < m_; }
  int Index(Cell c) const { return c.y * m_ + c.x; }
  void DecodePositions(const float* obs);
  void UpdateBelief(const float* obs);
  void SmoothBelief();
  void ComputeEntropyAndFires();
  int DistanceToActionAgents(Cell c) const;
  void CandidateMoves(Cell p, std::vector<int>* moves) const;
  double TieBreakTerm(Cell end) const;
  void PrepareJointSearch();
  double ScoreJoint(const std::vector<int>& joint);
  void ConsiderJoint(const std::vector<int>& joint, double* best_score);
  void ActPerception(int32_t* actions);
  Cell NearestPerceptionAgent(Cell p) const;
  void ActAction(int32_t* actions);

  std::shared_ptr<const core::EnvSpec> spec_;
  int m_;
  int v_;
  int window_;       // 2v + 1
  int fire_offset_;  // offset of the fire channel in a perception observation
  int n_perception_;
  int n_action_;
  Rng rng_;

  // Episode memory, row-major [y * m + x].
  std::vector<double> belief_;
  std::vector<uint8_t> observed_;

  // Per-step state and scratch.
  std::vector<Cell> pos_;  // all agents, env order
  std::vector<double> smoothed_;
  std::vector<double> smooth_tmp_;
  std::vector<double> entropy_;
  std::vector<Cell> known_fires_;
  std::vector<std::vector<int>> candidates_;  // per perception agent
  std::vector<double> tie_break_;             // perception agent x 4 moves
  std::vector<uint8_t> excluded_;             // within Chebyshev 1 of a perception agent
  std::vector<uint32_t> stamp_;               // revealed-set marks of the current joint action
  uint32_t epoch_ = 0;
  std::vector<int> joint_;
  std::vector<size_t> digit_;  // odometer over the candidate lists
  std::vector<int> best_joint_;
  std::vector<double> cost_;
  std::vector<int> assigned_;  // known fire of each action agent, or -1
  std::vector<Cell> targets_;
};

FireCommanderHeuristic::FireCommanderHeuristic(std::shared_ptr<const core::EnvSpec> spec)
    : spec_(std::move(spec)),
      m_(spec_->map_size),
      v_(spec_->vision),
      window_(2 * v_ + 1),
      fire_offset_(2 + kFireChannel * window_ * window_),
      n_perception_(spec_->classes[0].count),
      n_action_(spec_->num_classes() > 1 ? spec_->classes[1].count : 0) {
  MIXTURE_CHECK(spec_->domain == core::Domain::kFireCommander ||
                spec_->domain == core::Domain::kSimpleFireCommander);
  MIXTURE_CHECK(spec_->classes[0].name == "perception");
  const size_t cells = static_cast<size_t>(m_) * m_;
  belief_.resize(cells);
  observed_.resize(cells);
  smoothed_.resize(cells);
  smooth_tmp_.resize(cells);
  entropy_.resize(cells);
  excluded_.resize(cells);
  stamp_.resize(cells);
  pos_.resize(spec_->num_agents());
  candidates_.resize(n_perception_);
  tie_break_.resize(static_cast<size_t>(n_perception_) * 4);
  joint_.resize(n_perception_);
  digit_.resize(n_perception_);
  best_joint_.resize(n_perception_);
  targets_.resize(n_action_);
  known_fires_.reserve(cells);
  Reset(0);
}

void FireCommanderHeuristic::Reset(uint64_t seed) {
  rng_.Seed(seed);
  std::fill(belief_.begin(), belief_.end(), kPriorBelief);
  std::fill(observed_.begin(), observed_.end(), 0);
  std::fill(stamp_.begin(), stamp_.end(), 0);
  epoch_ = 0;
}

void FireCommanderHeuristic::Act(const float* obs, int32_t* actions) {
  DecodePositions(obs);
  UpdateBelief(obs);
  SmoothBelief();
  ComputeEntropyAndFires();
  ActPerception(actions);
  ActAction(actions);
}

void FireCommanderHeuristic::DecodePositions(const float* obs) {
  for (int i = 0; i < spec_->num_agents(); ++i) {
    const float* o = obs + spec_->obs_offset[i];
    pos_[i] = {DecodeCoord(o[0], m_), DecodeCoord(o[1], m_)};
  }
}

void FireCommanderHeuristic::UpdateBelief(const float* obs) {
  for (int i = 0; i < n_perception_; ++i) {
    const float* fire = obs + spec_->obs_offset[i] + fire_offset_;
    for (int wy = 0; wy < window_; ++wy) {
      for (int wx = 0; wx < window_; ++wx) {
        const Cell c{pos_[i].x - v_ + wx, pos_[i].y - v_ + wy};
        if (!InMap(c)) continue;
        belief_[Index(c)] = fire[wy * window_ + wx];
        observed_[Index(c)] = 1;
      }
    }
  }
}

void FireCommanderHeuristic::SmoothBelief() {
  Smooth(belief_.data(), m_, m_, smooth_tmp_.data(), smoothed_.data());
  for (size_t k = 0; k < belief_.size(); ++k) belief_[k] = std::max(belief_[k], smoothed_[k]);
}

void FireCommanderHeuristic::ComputeEntropyAndFires() {
  known_fires_.clear();
  for (int y = 0; y < m_; ++y) {
    for (int x = 0; x < m_; ++x) {
      const int k = y * m_ + x;
      entropy_[k] = BinaryEntropy(belief_[k]);
      if (belief_[k] == 1.0) known_fires_.push_back({x, y});
    }
  }
  // Never-observed cells: clamp and round as numpy's round(x, 5) (multiply, rint, divide).
  for (size_t k = 0; k < belief_.size(); ++k) {
    if (observed_[k]) continue;
    const double p = std::max(belief_[k], kMinUnobservedBelief);
    belief_[k] = std::nearbyint(p * kRoundingScale) / kRoundingScale;
  }
}

int FireCommanderHeuristic::DistanceToActionAgents(Cell c) const {
  if (n_action_ == 0) return 0;
  int best = INT_MAX;
  for (int j = 0; j < n_action_; ++j) best = std::min(best, Manhattan(c, pos_[n_perception_ + j]));
  return best;
}

void FireCommanderHeuristic::CandidateMoves(Cell p, std::vector<int>* moves) const {
  const int leash = v_ + 2;
  int best = INT_MAX;
  moves->clear();
  for (int a = kUp; a <= kLeft; ++a) {
    const Cell dest{p.x + kDx[a], p.y + kDy[a]};
    if (!InMap(dest)) continue;
    const int d = DistanceToActionAgents(dest);
    if (d < best) {
      if (best > leash) moves->clear();
      best = d;
    }
    if (d == best || d <= leash) moves->push_back(a);
  }
}

// QUIRK Q7: the distance swaps the cell's coordinates (it measures to (py, px)).
double FireCommanderHeuristic::TieBreakTerm(Cell end) const {
  double sum = 0.0;
  for (int py = 0; py < m_; ++py) {
    for (int px = 0; px < m_; ++px) {
      const int d = std::abs(end.x - py) + std::abs(end.y - px);
      sum += entropy_[py * m_ + px] / (kTieBreakOffset + d);
    }
  }
  return sum;
}

void FireCommanderHeuristic::PrepareJointSearch() {
  std::fill(excluded_.begin(), excluded_.end(), 0);
  for (int i = 0; i < n_perception_; ++i) {
    for (int dy = -1; dy <= 1; ++dy) {
      for (int dx = -1; dx <= 1; ++dx) {
        const Cell c{pos_[i].x + dx, pos_[i].y + dy};
        if (InMap(c)) excluded_[Index(c)] = 1;
      }
    }
  }
  for (int i = 0; i < n_perception_; ++i) {
    CandidateMoves(pos_[i], &candidates_[i]);
    for (int a : candidates_[i]) {
      tie_break_[i * 4 + a] = TieBreakTerm({pos_[i].x + kDx[a], pos_[i].y + kDy[a]});
    }
  }
}

// Entropy of the new leading window edges (union, minus cells next to any perception agent)
// plus the tie-break term.
double FireCommanderHeuristic::ScoreJoint(const std::vector<int>& joint) {
  ++epoch_;
  double revealed = 0.0;
  double tie = 0.0;
  for (int i = 0; i < n_perception_; ++i) {
    const int a = joint[i];
    const int rx = -kDy[a];  // rot90(d) = (-dy, dx)
    const int ry = kDx[a];
    for (int k = -v_; k <= v_; ++k) {
      const Cell c{pos_[i].x + (v_ + 1) * kDx[a] + k * rx, pos_[i].y + (v_ + 1) * kDy[a] + k * ry};
      if (!InMap(c) || excluded_[Index(c)] || stamp_[Index(c)] == epoch_) continue;
      stamp_[Index(c)] = epoch_;
      revealed += entropy_[Index(c)];
    }
    tie += tie_break_[i * 4 + a];
  }
  return revealed + kTieBreakWeight * tie;
}

void FireCommanderHeuristic::ConsiderJoint(const std::vector<int>& joint, double* best_score) {
  const double score = ScoreJoint(joint);
  if (score > *best_score) {
    *best_score = score;
    best_joint_ = joint;
  }
}

// Up to 100 sampled joint actions, or the whole Cartesian product (first agent slowest).
void FireCommanderHeuristic::ActPerception(int32_t* actions) {
  if (n_perception_ == 0) return;
  PrepareJointSearch();
  int64_t total = 1;
  for (const auto& c : candidates_) {
    total *= static_cast<int64_t>(c.size());
    if (total > kMaxJointActions) break;
  }
  double best = -std::numeric_limits<double>::infinity();
  if (total > kMaxJointActions) {
    for (int s = 0; s < kMaxJointActions; ++s) {
      for (int i = 0; i < n_perception_; ++i) {
        const auto& c = candidates_[i];
        joint_[i] = c[rng_.UniformInt(static_cast<uint32_t>(c.size()))];
      }
      ConsiderJoint(joint_, &best);
    }
  } else {
    std::fill(digit_.begin(), digit_.end(), 0);
    for (int64_t n = 0; n < total; ++n) {
      for (int i = 0; i < n_perception_; ++i) joint_[i] = candidates_[i][digit_[i]];
      ConsiderJoint(joint_, &best);
      for (int i = n_perception_ - 1; i >= 0; --i) {
        if (++digit_[i] < candidates_[i].size()) break;
        digit_[i] = 0;
      }
    }
  }
  for (int i = 0; i < n_perception_; ++i) actions[i] = best_joint_[i];
}

Cell FireCommanderHeuristic::NearestPerceptionAgent(Cell p) const {
  Cell best = p;
  int best_d = INT_MAX;
  for (int i = 0; i < n_perception_; ++i) {
    const int d = Manhattan(p, pos_[i]);
    if (d < best_d) {
      best_d = d;
      best = pos_[i];
    }
  }
  return best;
}

void FireCommanderHeuristic::ActAction(int32_t* actions) {
  const int n_fires = static_cast<int>(known_fires_.size());
  assigned_.assign(n_action_, -1);
  if (n_fires > 0 && n_action_ > 0) {
    cost_.resize(static_cast<size_t>(n_action_) * n_fires);
    for (int j = 0; j < n_action_; ++j) {
      for (int f = 0; f < n_fires; ++f) {
        cost_[j * n_fires + f] = Manhattan(pos_[n_perception_ + j], known_fires_[f]);
      }
    }
    assigned_ = AssignRectangular(cost_, n_action_, n_fires);
  }
  for (int j = 0; j < n_action_; ++j) {
    const Cell p = pos_[n_perception_ + j];
    targets_[j] = assigned_[j] >= 0 ? known_fires_[assigned_[j]] : NearestPerceptionAgent(p);
  }
  for (int j = 0; j < n_action_; ++j) {
    const Cell p = pos_[n_perception_ + j];
    int32_t& action = actions[n_perception_ + j];
    if (belief_[Index(p)] == 1.0) {
      action = kInteract;
      belief_[Index(p)] = 0.0;
      continue;
    }
    // QUIRK Q7: every known fire not under an action agent counts, not only nearby ones.
    int best_f = -1;
    int best_d = INT_MAX;
    for (int f = 0; f < n_fires; ++f) {
      bool occupied = false;
      for (int k = 0; k < n_action_ && !occupied; ++k) {
        occupied = pos_[n_perception_ + k] == known_fires_[f];
      }
      const int d = Manhattan(known_fires_[f], targets_[j]);
      if (!occupied && d < best_d) {
        best_d = d;
        best_f = f;
      }
    }
    action = DirectionTo(p, best_f >= 0 ? known_fires_[best_f] : targets_[j]);
  }
}

}  // namespace

std::unique_ptr<Heuristic> MakeFireCommanderHeuristic(std::shared_ptr<const core::EnvSpec> spec) {
  return std::make_unique<FireCommanderHeuristic>(std::move(spec));
}

void GaussianSmoothMirror(const std::vector<double>& in, int width, int height,
                          std::vector<double>* out) {
  MIXTURE_CHECK(static_cast<int>(in.size()) == width * height && out != &in);
  std::vector<double> tmp(in.size());
  out->resize(in.size());
  Smooth(in.data(), width, height, tmp.data(), out->data());
}

}  // namespace mixture::envs
