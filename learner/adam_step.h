// The optimiser step of the fused PPO update as plain loops over each parameter's data: the
// global gradient-norm clip of torch::nn::utils::clip_grad_norm_ and the step of
// torch::optim::Adam (no weight decay, no AMSGrad), the latter reading and writing the
// optimiser's own state (step count, first and second moments), so checkpoints, --resume and
// the LibTorch step stay interchangeable. Per parameter it is one pass instead of the dozen
// small tensor operations of the LibTorch versions. Includes <torch/torch.h>: learner files only.
#pragma once

#include <torch/torch.h>

#include <algorithm>
#include <cstdint>
#include <vector>

namespace mixture::learner {

// Scales every defined gradient of `params` by ClipCoefficient(total 2-norm, max_norm).
// Returns the total norm before clipping.
double ClipGradNorm(const std::vector<torch::Tensor>& params, double max_norm);

// One Adam step over every parameter of `opt` that has a gradient. Fails (MIXTURE_CHECK) on
// options the loop does not implement (weight decay, AMSGrad). With parts > 1, only the
// parameters of share `part` (contiguous runs of about numel / parts elements): calls with
// part = 0 .. parts - 1 on different threads together make one step, bit-identical to
// parts = 1, provided AdamEnsureState ran before (they only read the state map).
// `grad_scale` multiplies every gradient as it is read (the clip coefficient, applied without
// writing the gradients back: the same floats as scaling them first).
void AdamStep(torch::optim::Adam& opt, int part = 0, int parts = 1, float grad_scale = 1.0f);

// The squared 2-norm of the defined gradients of `params` in share `part` of `parts`
// (contiguous runs of about numel / parts elements), for a clip split over threads.
double GradNormSquared(const std::vector<torch::Tensor>& params, int part, int parts);

// Whether the parameter whose elements start at `start` (of `total`) is in share `part` of
// `parts`: contiguous runs of about total / parts elements, the split every parameter-wise
// step over threads uses (AdamStep, GradNormSquared, FusedPpo::SumGradients).
inline bool InShare(int64_t start, int64_t total, int part, int parts) {
  return parts == 1 || std::min<int64_t>(parts - 1, start * parts / total) == part;
}

// Creates the optimiser state of every parameter with a gradient that has none yet.
void AdamEnsureState(torch::optim::Adam& opt);

}  // namespace mixture::learner
