// The optimiser of every learner update: torch::optim::Adam's algorithm (no weight decay, no
// AMSGrad) as one vectorised pass per parameter, with its own state (per parameter: step count,
// first and second moments) and its own checkpoint format, so nothing depends on how LibTorch
// files its optimiser state. Both update backends use it; tests/learner/adam_step_test.cc checks
// it against torch::optim::Adam. Also the global gradient-norm clip of
// torch::nn::utils::clip_grad_norm_ as plain loops. Includes <torch/torch.h>: learner files only.
#pragma once

#include <torch/torch.h>

#include <algorithm>
#include <cstdint>
#include <vector>

#include "common/status.h"

namespace mixture::learner {

// Scales every defined gradient of `params` by ClipCoefficient(total 2-norm, max_norm).
// Returns the total norm before clipping.
double ClipGradNorm(const std::vector<torch::Tensor>& params, double max_norm);

// The squared 2-norm of the defined gradients of `params` in share `part` of `parts`
// (contiguous runs of about numel / parts elements), for a clip split over threads.
double GradNormSquared(const std::vector<torch::Tensor>& params, int part, int parts);

// Whether the parameter whose elements start at `start` (of `total`) is in share `part` of
// `parts`: contiguous runs of about total / parts elements, the split every parameter-wise
// step over threads uses (Adam::Step, GradNormSquared, FusedPpo::SumGradients).
inline bool InShare(int64_t start, int64_t total, int part, int parts) {
  return parts == 1 || std::min<int64_t>(parts - 1, start * parts / total) == part;
}

// Adam over a fixed list of float, contiguous parameters. A parameter's state is created at its
// first step with a gradient (as torch::optim::Adam does). Not thread-safe, except Step with
// parts > 1: calls with part = 0 .. parts - 1 on different threads together make one step,
// bit-identical to parts = 1, provided EnsureState ran before (each call touches only its share).
class Adam {
 public:
  Adam(std::vector<torch::Tensor> params, double lr, double beta1 = 0.9, double beta2 = 0.999,
       double eps = 1e-8);

  const std::vector<torch::Tensor>& params() const { return params_; }
  double lr() const { return lr_; }

  // Zeroes every defined gradient in place (torch::optim::Optimizer::zero_grad of LibTorch 1.13).
  void ZeroGrad();
  // Creates the state of every parameter with a gradient that has none yet.
  void EnsureState();
  // One step over the parameters of share `part` of `parts` that have a gradient, every
  // gradient multiplied by `grad_scale` as it is read (a clip coefficient, applied without
  // writing the gradients back: the same floats as scaling them first).
  void Step(int part = 0, int parts = 1, float grad_scale = 1.0f);

  // The state in the project's own archive layout: "adam_format" (1), "parameters" (count),
  // and per parameter i "step/i", "exp_avg/i", "exp_avg_sq/i" (0 and zeros for a parameter that
  // has taken no step; Load gives it no state again).
  void Save(torch::serialize::OutputArchive& ar) const;
  // Replaces the state from an archive Save wrote for the same parameter shapes; DataLoss naming
  // the parameter on another count, shape or dtype, a negative step, or LibTorch's own
  // optimiser format (checkpoints written before the optimiser had its own state).
  Status Load(torch::serialize::InputArchive& ar);

  // Parameter i's step count (0 before its first step) and moments (undefined before it).
  int64_t step_count(size_t i) const { return state_[i].step; }
  const torch::Tensor& exp_avg(size_t i) const { return state_[i].exp_avg; }
  const torch::Tensor& exp_avg_sq(size_t i) const { return state_[i].exp_avg_sq; }

 private:
  struct ParamState {
    int64_t step = 0;
    torch::Tensor exp_avg, exp_avg_sq;
  };
  std::vector<torch::Tensor> params_;
  std::vector<ParamState> state_;  // one per parameter, in params_ order
  double lr_, beta1_, beta2_, eps_;
};

}  // namespace mixture::learner
