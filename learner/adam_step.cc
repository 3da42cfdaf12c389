#include "learner/adam_step.h"

#include <Eigen/Core>
#include <c10/util/C++17.h>

#include <algorithm>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstdint>
#include <memory>
#include <string>

#include "common/logging.h"
#include "kernels/cpu_clones.h"

namespace mixture::learner {
namespace {

// One pass over a parameter: both moments and the weight (vectorised; no aliasing). Built
// for AVX2 + FMA as well as the baseline, picked at load time by the CPU (the divide and the
// square root bound the loop: 8 lanes instead of 4). inv_root_bc2 = 1 / sqrt(bias
// correction 2): a product instead of LibTorch's division, one rounding apart.
MIXTURE_AVX2_CLONES
void Update(int64_t n, const float* __restrict g, float* __restrict m, float* __restrict v,
            float* __restrict w, float b1, float a1, float b2, float a2, float inv_root_bc2,
            float eps, float step, float scale) {
  for (int64_t i = 0; i < n; ++i) {
    const float gi = g[i] * scale;  // exact for scale 1
    const float mi = m[i] * b1 + a1 * gi;
    const float vi = v[i] * b2 + a2 * gi * gi;
    m[i] = mi;
    v[i] = vi;
    w[i] += step * mi / (std::sqrt(vi) * inv_root_bc2 + eps);
  }
}

}  // namespace

double ClipGradNorm(const std::vector<torch::Tensor>& params, double max_norm) {
  const double norm = std::sqrt(GradNormSquared(params, 0, 1));
  const double coef = max_norm / (norm + 1e-6);
  if (coef < 1.0) {
    const float c = static_cast<float>(coef);
    for (const torch::Tensor& p : params) {
      if (!p.grad().defined()) continue;
      Eigen::Map<Eigen::ArrayXf>(p.grad().data_ptr<float>(), p.grad().numel()) *= c;
    }
  }
  return norm;
}

namespace {
// The key torch::optim::Adam files a parameter's state under: its TensorImpl's address as
// c10::guts::to_string writes it ("0x" and lowercase hex, as an ostream prints a pointer),
// formatted without a stream (this runs for every parameter of every step).
std::string StateKey(const torch::Tensor& p) {
  char key[2 + 2 * sizeof(void*) + 1];
  std::snprintf(key, sizeof(key), "0x%" PRIxPTR, reinterpret_cast<uintptr_t>(p.unsafeGetTensorImpl()));
  return key;
}
}  // namespace

void AdamEnsureState(torch::optim::Adam& opt) {
  auto& states = opt.state();
  for (auto& group : opt.param_groups()) {
    for (torch::Tensor& p : group.params()) {
      // The keys must be LibTorch's own (checkpoints and torch's step find the state by them).
      MIXTURE_CHECK(StateKey(p) == c10::guts::to_string(p.unsafeGetTensorImpl()));
      if (!p.grad().defined() || states.count(StateKey(p)) > 0) continue;
      auto state = std::make_unique<torch::optim::AdamParamState>();
      state->step(0);
      state->exp_avg(torch::zeros_like(p, torch::MemoryFormat::Preserve));
      state->exp_avg_sq(torch::zeros_like(p, torch::MemoryFormat::Preserve));
      states.emplace(StateKey(p), std::move(state));
    }
  }
}

double GradNormSquared(const std::vector<torch::Tensor>& params, int part, int parts) {
  MIXTURE_CHECK(parts >= 1 && part >= 0 && part < parts);
  int64_t total = 0;
  for (const torch::Tensor& p : params) total += p.grad().defined() ? p.numel() : 0;
  double sum = 0.0;
  int64_t before = 0;
  for (const torch::Tensor& p : params) {
    if (!p.grad().defined()) continue;
    const int64_t start = before;
    before += p.numel();
    if (!InShare(start, total, part, parts)) continue;
    const torch::Tensor g = p.grad();
    MIXTURE_CHECK(g.is_contiguous() && g.scalar_type() == torch::kFloat);
    sum += Eigen::Map<const Eigen::VectorXf>(g.data_ptr<float>(), g.numel()).squaredNorm();
  }
  return sum;
}

void AdamStep(torch::optim::Adam& opt, int part, int parts, float grad_scale) {
  MIXTURE_CHECK(parts >= 1 && part >= 0 && part < parts);
  torch::NoGradGuard no_grad;
  if (parts == 1) AdamEnsureState(opt);
  auto& states = opt.state();
  int64_t total = 0;
  for (auto& group : opt.param_groups()) {
    for (torch::Tensor& p : group.params()) total += p.grad().defined() ? p.numel() : 0;
  }
  int64_t before = 0;  // elements of the parameters (with gradients) ahead of this one
  for (auto& group : opt.param_groups()) {
    const auto& options = static_cast<const torch::optim::AdamOptions&>(group.options());
    MIXTURE_CHECK(options.weight_decay() == 0 && !options.amsgrad());
    const double beta1 = std::get<0>(options.betas()), beta2 = std::get<1>(options.betas());
    for (torch::Tensor& p : group.params()) {
      if (!p.grad().defined()) continue;
      const int64_t start = before;
      before += p.numel();
      if (!InShare(start, total, part, parts)) continue;
      MIXTURE_CHECK(p.is_contiguous() && p.grad().is_contiguous() && p.scalar_type() == torch::kFloat);
      // The state lives where torch::optim::Adam keeps it, under the same key.
      auto it = states.find(StateKey(p));
      MIXTURE_CHECK(it != states.end());
      auto& state = static_cast<torch::optim::AdamParamState&>(*it->second);
      state.step(state.step() + 1);
      const double bc1 = 1.0 - std::pow(beta1, static_cast<double>(state.step()));
      const double bc2 = 1.0 - std::pow(beta2, static_cast<double>(state.step()));
      const float b1 = static_cast<float>(beta1), b2 = static_cast<float>(beta2);
      const float a1 = static_cast<float>(1.0 - beta1), a2 = static_cast<float>(1.0 - beta2);
      const float inv_root_bc2 = static_cast<float>(1.0 / std::sqrt(bc2));
      const float eps = static_cast<float>(options.eps());
      const float step = static_cast<float>(-options.lr() / bc1);
      MIXTURE_CHECK(state.exp_avg().is_contiguous() && state.exp_avg_sq().is_contiguous());
      float* w = p.data_ptr<float>();
      const float* g = p.grad().data_ptr<float>();
      float* m = state.exp_avg().data_ptr<float>();
      float* v = state.exp_avg_sq().data_ptr<float>();
      Update(p.numel(), g, m, v, w, b1, a1, b2, a2, inv_root_bc2, eps, step, grad_scale);
    }
  }
}

}  // namespace mixture::learner
