#include "learner/adam_step.h"

#include <Eigen/Core>

#include <cmath>
#include <cstdint>
#include <string>
#include <utility>

#include "common/logging.h"
#include "kernels/cpu_clones.h"
#include "learner/state_files.h"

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

// Archive key `key` as a contiguous copy of a tensor of p's shape and dtype.
StatusOr<torch::Tensor> ReadMoment(torch::serialize::InputArchive& ar, const std::string& key,
                                   const torch::Tensor& p) {
  ASSIGN_OR_RETURN(const torch::Tensor t,
                   ReadTensorLike(ar, key, p, "optimiser state " + key, "the parameter's"));
  return t.contiguous().clone();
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

Adam::Adam(std::vector<torch::Tensor> params, double lr, double beta1, double beta2, double eps)
    : params_(std::move(params)), state_(params_.size()), lr_(lr), beta1_(beta1), beta2_(beta2), eps_(eps) {
  for (const torch::Tensor& p : params_) {
    MIXTURE_CHECK(p.is_contiguous() && p.scalar_type() == torch::kFloat);
  }
}

void Adam::ZeroGrad() {
  for (torch::Tensor& p : params_) {
    if (!p.grad().defined()) continue;
    p.mutable_grad().detach_();
    p.mutable_grad().zero_();
  }
}

void Adam::EnsureState() {
  torch::NoGradGuard no_grad;
  for (size_t i = 0; i < params_.size(); ++i) {
    if (!params_[i].grad().defined() || state_[i].exp_avg.defined()) continue;
    state_[i].exp_avg = torch::zeros_like(params_[i], torch::MemoryFormat::Contiguous);
    state_[i].exp_avg_sq = torch::zeros_like(params_[i], torch::MemoryFormat::Contiguous);
  }
}

void Adam::Step(int part, int parts, float grad_scale) {
  MIXTURE_CHECK(parts >= 1 && part >= 0 && part < parts);
  if (parts == 1) EnsureState();
  int64_t total = 0;
  for (const torch::Tensor& p : params_) total += p.grad().defined() ? p.numel() : 0;
  const float b1 = static_cast<float>(beta1_), b2 = static_cast<float>(beta2_);
  const float a1 = static_cast<float>(1.0 - beta1_), a2 = static_cast<float>(1.0 - beta2_);
  const float eps = static_cast<float>(eps_);
  int64_t before = 0;  // elements of the parameters (with gradients) ahead of this one
  for (size_t i = 0; i < params_.size(); ++i) {
    torch::Tensor& p = params_[i];
    if (!p.grad().defined()) continue;
    const int64_t start = before;
    before += p.numel();
    if (!InShare(start, total, part, parts)) continue;
    ParamState& s = state_[i];
    MIXTURE_CHECK(s.exp_avg.defined() && p.grad().is_contiguous());
    ++s.step;
    const double bc1 = 1.0 - std::pow(beta1_, static_cast<double>(s.step));
    const double bc2 = 1.0 - std::pow(beta2_, static_cast<double>(s.step));
    const float inv_root_bc2 = static_cast<float>(1.0 / std::sqrt(bc2));
    const float step = static_cast<float>(-lr_ / bc1);
    Update(p.numel(), p.grad().data_ptr<float>(), s.exp_avg.data_ptr<float>(), s.exp_avg_sq.data_ptr<float>(),
           p.data_ptr<float>(), b1, a1, b2, a2, inv_root_bc2, eps, step, grad_scale);
  }
}

void Adam::Save(torch::serialize::OutputArchive& ar) const {
  ar.write("adam_format", torch::tensor(int64_t{1}));
  ar.write("parameters", torch::tensor(static_cast<int64_t>(params_.size())));
  // Every parameter, with zero moments at step 0 for one that has taken no step (the state its
  // first step would start from): the archive's keys, and so the TorchScript source LibTorch
  // stores with them, depend on the model alone (state_files.h ParseArchive compares it).
  for (size_t i = 0; i < params_.size(); ++i) {
    const ParamState& s = state_[i];
    const std::string n = std::to_string(i);
    const bool stepped = s.exp_avg.defined();
    ar.write("step/" + n, torch::tensor(stepped ? s.step : int64_t{0}));
    ar.write("exp_avg/" + n, stepped ? s.exp_avg : torch::zeros_like(params_[i], torch::MemoryFormat::Contiguous));
    ar.write("exp_avg_sq/" + n,
             stepped ? s.exp_avg_sq : torch::zeros_like(params_[i], torch::MemoryFormat::Contiguous));
  }
}

Status Adam::Load(torch::serialize::InputArchive& ar) {
  torch::Tensor format;
  if (!ar.try_read("adam_format", format)) {
    return DataLossError("optimiser state in LibTorch's own format (a checkpoint of a build before the "
                         "optimiser kept its own state): resume it with the build that wrote it, or start afresh");
  }
  if (format.numel() != 1 || format.scalar_type() != torch::kInt64 || format.item<int64_t>() != 1) {
    return DataLossError("optimiser state has an unknown adam_format");
  }
  ASSIGN_OR_RETURN(const int64_t count, ReadCount(ar, "parameters"));
  if (count != static_cast<int64_t>(params_.size())) {
    return DataLossError("optimiser state has " + std::to_string(count) + " parameters, the model " +
                         std::to_string(params_.size()));
  }
  std::vector<ParamState> loaded(params_.size());
  for (size_t i = 0; i < params_.size(); ++i) {
    const std::string n = std::to_string(i);
    torch::Tensor step;
    if (!ar.try_read("step/" + n, step)) continue;  // no step taken yet (archives before every parameter was saved)
    ASSIGN_OR_RETURN(const int64_t steps, ReadCount(ar, "step/" + n));
    ASSIGN_OR_RETURN(torch::Tensor exp_avg, ReadMoment(ar, "exp_avg/" + n, params_[i]));
    ASSIGN_OR_RETURN(torch::Tensor exp_avg_sq, ReadMoment(ar, "exp_avg_sq/" + n, params_[i]));
    if (steps == 0) continue;  // no step taken yet: no state, as before the save
    loaded[i] = ParamState{steps, std::move(exp_avg), std::move(exp_avg_sq)};
  }
  state_ = std::move(loaded);
  return Status::Ok();
}

}  // namespace mixture::learner
