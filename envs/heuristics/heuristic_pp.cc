#include "envs/heuristics/heuristic_pp.h"

#include <algorithm>
#include <limits>

#include "common/logging.h"

namespace mixture::envs {

PreyHeuristicBase::PreyHeuristicBase(std::shared_ptr<const core::EnvSpec> spec, int prey_channel)
    : spec_(std::move(spec)),
      m_(spec_->map_size),
      v_(spec_->vision),
      n_predators_(spec_->classes[0].count),
      prey_channel_(prey_channel),
      seen_(m_ * m_),
      prey_known_(m_ * m_),
      predators_(n_predators_),
      explorer_(m_) {
  MIXTURE_CHECK(spec_->classes[0].name == "predator");
  MIXTURE_CHECK(prey_channel_ < spec_->channels);
}

void PreyHeuristicBase::ResetMemory(uint64_t seed) {
  rng_.Seed(seed);
  std::fill(seen_.begin(), seen_.end(), 0);
  std::fill(prey_known_.begin(), prey_known_.end(), 0);
}

Cell PreyHeuristicBase::DecodePos(const float* obs, int agent) const {
  const float* p = obs + spec_->obs_offset[agent];
  return {DecodeCoord(p[0], m_), DecodeCoord(p[1], m_)};
}

void PreyHeuristicBase::ObservePredators(const float* obs) {
  const int w = 2 * v_ + 1;
  for (int i = 0; i < n_predators_; ++i) {
    const Cell p = DecodePos(obs, i);
    predators_[i] = p;
    const float* prey = obs + spec_->obs_offset[i] + 2 + prey_channel_ * w * w;
    for (int r = 0; r < w; ++r) {
      const int y = p.y - v_ + r;
      if (y < 0 || y >= m_) continue;
      for (int c = 0; c < w; ++c) {
        const int x = p.x - v_ + c;
        if (x < 0 || x >= m_) continue;
        seen_[y * m_ + x] = 1;
        if (prey[r * w + c] > 0.5f) prey_known_[y * m_ + x] = 1;
      }
    }
  }
}

bool PreyHeuristicBase::AnyPreyKnown() const {
  return std::find(prey_known_.begin(), prey_known_.end(), 1) != prey_known_.end();
}

Cell PreyHeuristicBase::NearestPrey(Cell from) const {
  Cell best;
  int best_dist = std::numeric_limits<int>::max();
  for (int y = 0; y < m_; ++y) {
    for (int x = 0; x < m_; ++x) {
      if (!prey_known_[y * m_ + x]) continue;
      const int d = Manhattan(from, {x, y});
      if (d < best_dist) {
        best_dist = d;
        best = {x, y};
      }
    }
  }
  MIXTURE_CHECK(best_dist != std::numeric_limits<int>::max());
  return best;
}

void PreyHeuristicBase::ChasePrey(int32_t* actions) const {
  for (int i = 0; i < n_predators_; ++i) {
    actions[i] = DirectionTo(predators_[i], NearestPrey(predators_[i]));
  }
}

void PreyHeuristicBase::ExplorePredators(int32_t* actions) {
  explorer_.Explore(v_, predators_, seen_, rng_.NextU64(), actions);
}

PredatorPreyHeuristic::PredatorPreyHeuristic(std::shared_ptr<const core::EnvSpec> spec)
    : PreyHeuristicBase(std::move(spec), /*prey_channel=*/1) {
  MIXTURE_CHECK(spec_->domain == core::Domain::kPredatorPrey);
}

void PredatorPreyHeuristic::Reset(uint64_t seed) { ResetMemory(seed); }

void PredatorPreyHeuristic::Act(const float* obs, int32_t* actions) {
  ObservePredators(obs);
  if (AnyPreyKnown()) {
    ChasePrey(actions);
  } else {
    ExplorePredators(actions);
  }
}

PredatorCaptureHeuristic::PredatorCaptureHeuristic(std::shared_ptr<const core::EnvSpec> spec)
    : PreyHeuristicBase(std::move(spec), /*prey_channel=*/2),
      n_capture_(spec_->classes[1].count),
      captures_(n_capture_),
      last_captures_(n_capture_),
      seen_after_(m_ * m_) {
  MIXTURE_CHECK(spec_->domain == core::Domain::kPredatorCapture);
  MIXTURE_CHECK(spec_->classes[1].name == "capture");
}

void PredatorCaptureHeuristic::Reset(uint64_t seed) {
  ResetMemory(seed);
  has_last_ = false;
}

void PredatorCaptureHeuristic::InferFromCaptures(const float* obs) {
  for (int k = 0; k < n_capture_; ++k) captures_[k] = DecodePos(obs, n_predators_ + k);
  if (has_last_) {
    for (int k = 0; k < n_capture_; ++k) {
      const Cell last = last_captures_[k];
      if (captures_[k] == last) {
        prey_known_[last.y * m_ + last.x] = 1;
      } else {
        seen_[last.y * m_ + last.x] = 1;
      }
    }
  }
  last_captures_ = captures_;
  has_last_ = true;
}

void PredatorCaptureHeuristic::ExploreCaptures(const int32_t* predator_actions,
                                               int32_t* capture_actions) {
  seen_after_ = seen_;
  for (int i = 0; i < n_predators_; ++i) {
    const Cell dest{predators_[i].x + kDx[predator_actions[i]],
                    predators_[i].y + kDy[predator_actions[i]]};
    MarkWindow(dest, v_, m_, &seen_after_);
  }
  explorer_.Explore(0, captures_, seen_after_, rng_.NextU64(), capture_actions);
}

void PredatorCaptureHeuristic::Act(const float* obs, int32_t* actions) {
  InferFromCaptures(obs);
  ObservePredators(obs);
  int32_t* capture_actions = actions + n_predators_;
  if (AnyPreyKnown()) {
    ChasePrey(actions);
    for (int k = 0; k < n_capture_; ++k) {
      const int32_t a = DirectionTo(captures_[k], NearestPrey(captures_[k]));
      capture_actions[k] = a == kStay ? kInteract : a;
    }
  } else {
    ExplorePredators(actions);
    ExploreCaptures(actions, capture_actions);
  }
}

}  // namespace mixture::envs
