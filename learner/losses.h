// The learner's losses on tensors (§6.2, §7.1, §7.2). Per-agent inputs are [..., N] (any
// leading dims, e.g. [T, B, N] padded segments); `mask` has the leading dims ([T, B], float
// or bool, 1 = valid step) and may be undefined (= every step valid). Every loss sums
// per-agent means over the valid steps. Pure functions, thread-compatible.
#pragma once

#include <torch/torch.h>

#include <utility>

namespace mixture::learner {

// (A - mean) / (std + 1e-8) per agent over the valid steps, population std; no gradient.
torch::Tensor NormalizeAdvantages(const torch::Tensor& advantages, const torch::Tensor& mask = {});

// sum_i -mean(min(ratio * A, clip(ratio, 1 - clip, 1 + clip) * A)), ratio = exp(lp - lp_old),
// A = NormalizeAdvantages(advantages) (per agent, per minibatch).
torch::Tensor PpoPolicyLoss(const torch::Tensor& log_probs, const torch::Tensor& old_log_probs,
                            const torch::Tensor& advantages, const torch::Tensor& mask = {},
                            double clip = 0.2);

// sum_i mean((V_i - target_i)^2).
torch::Tensor ValueLoss(const torch::Tensor& values, const torch::Tensor& targets,
                        const torch::Tensor& mask = {});

// Behavioural cloning: sum_i -mean(log pi_i(a | o)) (joint negative log-likelihood).
torch::Tensor BcLoss(const torch::Tensor& log_probs, const torch::Tensor& mask = {});

// GAIL discriminator BCE (expert = 1, policy = 0) from logits [M, N] / [M', N]:
// -mean(log(1 - D(policy))) - mean(log D(expert)), each mean over all agents and rows.
torch::Tensor DiscriminatorLoss(const torch::Tensor& policy_logits,
                                const torch::Tensor& expert_logits);

// ComputeGae (returns.h) on CPU tensors: rewards, values [T, E, N] float, terminals [T, E]
// (bool or uint8) -> (advantages, targets) [T, E, N].
std::pair<torch::Tensor, torch::Tensor> ComputeGae(const torch::Tensor& rewards,
                                                   const torch::Tensor& values,
                                                   const torch::Tensor& terminals, double gamma,
                                                   double lambda);

}  // namespace mixture::learner
