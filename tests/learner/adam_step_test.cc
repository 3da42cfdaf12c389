// The loop clip + Adam step (learner/adam_step.h) against LibTorch's clip_grad_norm_ and
// torch::optim::Adam, whole and split by parameters over threads.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <thread>
#include <vector>

#include "learner/adam_step.h"

namespace mixture::learner {
namespace {

// Two equal sets of random parameters of the given shapes (requiring gradients).
void TwinParameters(const std::vector<std::vector<int64_t>>& shapes, std::vector<torch::Tensor>* a,
                    std::vector<torch::Tensor>* b) {
  for (const auto& s : shapes) {
    const torch::Tensor init = torch::randn(s);
    a->push_back(init.clone().set_requires_grad(true));
    b->push_back(init.clone().set_requires_grad(true));
  }
}

// ClipGradNorm + AdamStep against clip_grad_norm_ + torch::optim::Adam::step on the same
// parameters and gradients, over steps with and without an active clip, and the state they
// leave in the optimiser (what a checkpoint saves).
TEST(FusedAdam, MatchesLibTorchClipAndAdam) {
  torch::manual_seed(4);
  const std::vector<std::vector<int64_t>> shapes = {{64, 5}, {64}, {192, 64}, {1}};
  std::vector<torch::Tensor> mine, theirs;
  TwinParameters(shapes, &mine, &theirs);
  torch::optim::Adam opt_mine(mine, torch::optim::AdamOptions(3e-3));
  torch::optim::Adam opt_theirs(theirs, torch::optim::AdamOptions(3e-3));
  for (int step = 0; step < 6; ++step) {
    const double scale = step % 2 == 0 ? 0.01 : 10.0;  // odd steps clip, even ones do not
    for (size_t j = 0; j < shapes.size(); ++j) {
      const torch::Tensor g = torch::randn(shapes[j]) * scale;
      mine[j].mutable_grad() = g.clone();
      theirs[j].mutable_grad() = g.clone();
    }
    const double norm = ClipGradNorm(mine, 5.0);
    const double expected_norm = torch::nn::utils::clip_grad_norm_(theirs, 5.0);
    EXPECT_NEAR(norm, expected_norm, 1e-5 * expected_norm);
    AdamStep(opt_mine);
    opt_theirs.step();
    for (size_t j = 0; j < shapes.size(); ++j) {
      EXPECT_TRUE(torch::allclose(mine[j], theirs[j], 1e-5, 1e-6)) << "step " << step << " parameter " << j;
    }
  }
  for (size_t j = 0; j < shapes.size(); ++j) {
    const auto key = [](const torch::Tensor& t) { return c10::guts::to_string(t.unsafeGetTensorImpl()); };
    const auto& a = static_cast<torch::optim::AdamParamState&>(*opt_mine.state().at(key(mine[j])));
    const auto& b = static_cast<torch::optim::AdamParamState&>(*opt_theirs.state().at(key(theirs[j])));
    EXPECT_EQ(a.step(), b.step());
    EXPECT_TRUE(torch::allclose(a.exp_avg(), b.exp_avg(), 1e-5, 1e-7));
    EXPECT_TRUE(torch::allclose(a.exp_avg_sq(), b.exp_avg_sq(), 1e-5, 1e-9));
  }
}

// The step split by parameters over threads (parts 0 .. 2, each on its own thread), with the
// clip coefficient applied as the gradients are read, is bit-identical to clip + the whole
// step on one thread, and every parameter is updated exactly once; the partial norms add up.
TEST(FusedAdam, SplitStepIsBitIdentical) {
  torch::manual_seed(5);
  const std::vector<std::vector<int64_t>> shapes = {{64, 5}, {64}, {192, 64}, {1}, {7, 3}, {300}};
  std::vector<torch::Tensor> whole, split;
  TwinParameters(shapes, &whole, &split);
  torch::optim::Adam opt_whole(whole, torch::optim::AdamOptions(3e-3));
  torch::optim::Adam opt_split(split, torch::optim::AdamOptions(3e-3));
  for (int step = 0; step < 4; ++step) {
    for (size_t j = 0; j < shapes.size(); ++j) {
      const torch::Tensor g = torch::randn(shapes[j]);
      whole[j].mutable_grad() = g.clone();
      split[j].mutable_grad() = g.clone();
    }
    // Odd steps clip: scaling the gradients first, or as the split step reads them.
    const double max_norm = step % 2 == 1 ? 1.0 : 1e9;
    const double norm = ClipGradNorm(whole, max_norm);
    AdamStep(opt_whole);
    double sum = 0.0;
    for (int part = 0; part < 3; ++part) sum += GradNormSquared(split, part, 3);
    EXPECT_NEAR(std::sqrt(sum), norm, 1e-6 * norm);
    const double coef = max_norm / (norm + 1e-6);
    const float scale = coef < 1.0 ? static_cast<float>(coef) : 1.0f;
    AdamEnsureState(opt_split);
    std::vector<std::thread> threads;
    for (int part = 0; part < 3; ++part) {
      threads.emplace_back([&opt_split, part, scale] { AdamStep(opt_split, part, 3, scale); });
    }
    for (auto& t : threads) t.join();
    for (size_t j = 0; j < shapes.size(); ++j) {
      EXPECT_TRUE(torch::equal(whole[j], split[j])) << "step " << step << " parameter " << j;
    }
  }
}

}  // namespace
}  // namespace mixture::learner
