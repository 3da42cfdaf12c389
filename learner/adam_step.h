// The optimiser step of the fused PPO update as plain loops over each parameter's data: the
// global gradient-norm clip of torch::nn::utils::clip_grad_norm_ and the step of
// torch::optim::Adam (no weight decay, no AMSGrad), the latter reading and writing the
// optimiser's own state (step count, first and second moments), so checkpoints, --resume and
// the LibTorch step stay interchangeable. Per parameter it is one pass instead of the dozen
// small tensor operations of the LibTorch versions. Includes <torch/torch.h>: learner files only.
#pragma once

#include <torch/torch.h>

#include <vector>

namespace mixture::learner {

// Scales every defined gradient of `params` by min(1, max_norm / (total 2-norm + 1e-6)).
// Returns the total norm before clipping.
double ClipGradNorm(const std::vector<torch::Tensor>& params, double max_norm);

// One Adam step over every parameter of `opt` that has a gradient. Fails (MIXTURE_CHECK) on
// options the loop does not implement (weight decay, AMSGrad).
void AdamStep(torch::optim::Adam& opt);

}  // namespace mixture::learner
