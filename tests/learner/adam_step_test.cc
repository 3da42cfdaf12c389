// The project's Adam (learner/adam_step.h) against LibTorch's clip_grad_norm_ and
// torch::optim::Adam, whole and split by parameters over threads, and its own checkpoint format.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <sstream>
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

// ClipGradNorm + Adam::Step against clip_grad_norm_ + torch::optim::Adam::step on the same
// parameters and gradients, over steps with and without an active clip, and the state both
// keep (step counts and moments). One parameter never gets a gradient: neither steps it.
TEST(FusedAdam, MatchesLibTorchClipAndAdam) {
  torch::manual_seed(4);
  const std::vector<std::vector<int64_t>> shapes = {{64, 5}, {64}, {192, 64}, {1}, {3}};
  std::vector<torch::Tensor> mine, theirs;
  TwinParameters(shapes, &mine, &theirs);
  Adam opt_mine(mine, 3e-3);
  torch::optim::Adam opt_theirs(theirs, torch::optim::AdamOptions(3e-3));
  const size_t frozen = shapes.size() - 1;
  for (int step = 0; step < 6; ++step) {
    const double scale = step % 2 == 0 ? 0.01 : 10.0;  // odd steps clip, even ones do not
    for (size_t j = 0; j < frozen; ++j) {
      const torch::Tensor g = torch::randn(shapes[j]) * scale;
      mine[j].mutable_grad() = g.clone();
      theirs[j].mutable_grad() = g.clone();
    }
    const double norm = ClipGradNorm(mine, 5.0);
    const double expected_norm = torch::nn::utils::clip_grad_norm_(theirs, 5.0);
    EXPECT_NEAR(norm, expected_norm, 1e-5 * expected_norm);
    opt_mine.Step();
    opt_theirs.step();
    for (size_t j = 0; j < shapes.size(); ++j) {
      EXPECT_TRUE(torch::allclose(mine[j], theirs[j], 1e-5, 1e-6)) << "step " << step << " parameter " << j;
    }
  }
  for (size_t j = 0; j < frozen; ++j) {
    const auto key = c10::guts::to_string(theirs[j].unsafeGetTensorImpl());
    const auto& b = static_cast<torch::optim::AdamParamState&>(*opt_theirs.state().at(key));
    EXPECT_EQ(opt_mine.step_count(j), b.step());
    EXPECT_TRUE(torch::allclose(opt_mine.exp_avg(j), b.exp_avg(), 1e-5, 1e-7));
    EXPECT_TRUE(torch::allclose(opt_mine.exp_avg_sq(j), b.exp_avg_sq(), 1e-5, 1e-9));
  }
  EXPECT_EQ(opt_mine.step_count(frozen), 0);
  EXPECT_FALSE(opt_mine.exp_avg(frozen).defined());
}

// The step split by parameters over threads (parts 0 .. 2, each on its own thread), with the
// clip coefficient applied as the gradients are read, is bit-identical to clip + the whole
// step on one thread, and every parameter is updated exactly once; the partial norms add up.
TEST(FusedAdam, SplitStepIsBitIdentical) {
  torch::manual_seed(5);
  const std::vector<std::vector<int64_t>> shapes = {{64, 5}, {64}, {192, 64}, {1}, {7, 3}, {300}};
  std::vector<torch::Tensor> whole, split;
  TwinParameters(shapes, &whole, &split);
  Adam opt_whole(whole, 3e-3), opt_split(split, 3e-3);
  for (int step = 0; step < 4; ++step) {
    for (size_t j = 0; j < shapes.size(); ++j) {
      const torch::Tensor g = torch::randn(shapes[j]);
      whole[j].mutable_grad() = g.clone();
      split[j].mutable_grad() = g.clone();
    }
    // Odd steps clip: scaling the gradients first, or as the split step reads them.
    const double max_norm = step % 2 == 1 ? 1.0 : 1e9;
    const double norm = ClipGradNorm(whole, max_norm);
    opt_whole.Step();
    double sum = 0.0;
    for (int part = 0; part < 3; ++part) sum += GradNormSquared(split, part, 3);
    EXPECT_NEAR(std::sqrt(sum), norm, 1e-6 * norm);
    const double coef = max_norm / (norm + 1e-6);
    const float scale = coef < 1.0 ? static_cast<float>(coef) : 1.0f;
    opt_split.EnsureState();
    std::vector<std::thread> threads;
    for (int part = 0; part < 3; ++part) {
      threads.emplace_back([&opt_split, part, scale] { opt_split.Step(part, 3, scale); });
    }
    for (auto& t : threads) t.join();
    for (size_t j = 0; j < shapes.size(); ++j) {
      EXPECT_TRUE(torch::equal(whole[j], split[j])) << "step " << step << " parameter " << j;
      EXPECT_EQ(opt_whole.step_count(j), opt_split.step_count(j));
    }
  }
}

// Save then Load into a fresh optimiser over equal parameters continues bit-identically; an
// archive for other shapes, another count, or LibTorch's own optimiser format is refused.
TEST(FusedAdam, OwnCheckpointRoundTripsAndRefusesOthers) {
  torch::manual_seed(6);
  const std::vector<std::vector<int64_t>> shapes = {{8, 4}, {8}, {2}};
  std::vector<torch::Tensor> a, b;
  TwinParameters(shapes, &a, &b);
  Adam opt_a(a, 1e-2);
  auto grads = [&](std::vector<torch::Tensor>& ps) {
    for (size_t j = 0; j + 1 < shapes.size(); ++j) ps[j].mutable_grad() = torch::ones(shapes[j]) * (j + 1.0);
  };
  grads(a);
  opt_a.Step();
  opt_a.Step();
  std::stringstream bytes;
  {
    torch::serialize::OutputArchive out;
    opt_a.Save(out);
    out.save_to(bytes);
  }
  for (size_t j = 0; j < shapes.size(); ++j) b[j].data().copy_(a[j].data());
  Adam opt_b(b, 1e-2);
  torch::serialize::InputArchive in;
  in.load_from(bytes);
  ASSERT_TRUE(opt_b.Load(in).ok());
  EXPECT_EQ(opt_b.step_count(0), 2);
  EXPECT_EQ(opt_b.step_count(2), 0);
  grads(a);
  grads(b);
  opt_a.Step();
  opt_b.Step();
  for (size_t j = 0; j < shapes.size(); ++j) EXPECT_TRUE(torch::equal(a[j], b[j])) << "parameter " << j;

  std::vector<torch::Tensor> other = {torch::zeros({8, 5}), torch::zeros({8}), torch::zeros({2})};
  Adam opt_other(other, 1e-2);
  bytes.seekg(0);
  torch::serialize::InputArchive again;
  again.load_from(bytes);
  const Status wrong_shape = opt_other.Load(again);
  EXPECT_FALSE(wrong_shape.ok());
  EXPECT_NE(wrong_shape.ToString().find("exp_avg/0"), std::string::npos) << wrong_shape.ToString();

  Adam opt_fewer({torch::zeros({8, 4})}, 1e-2);
  bytes.seekg(0);
  torch::serialize::InputArchive third;
  third.load_from(bytes);
  EXPECT_FALSE(opt_fewer.Load(third).ok());

  torch::optim::Adam libtorch_opt(b, torch::optim::AdamOptions(1e-2));
  std::stringstream theirs;
  {
    torch::serialize::OutputArchive out;
    libtorch_opt.save(out);
    out.save_to(theirs);
  }
  torch::serialize::InputArchive old_format;
  old_format.load_from(theirs);
  const Status old = opt_b.Load(old_format);
  EXPECT_FALSE(old.ok());
  EXPECT_NE(old.ToString().find("LibTorch's own format"), std::string::npos) << old.ToString();
}

}  // namespace
}  // namespace mixture::learner
