// Losses: small golden cases, masks, and that each loss decreases over 50 Adam steps on a fixed
// batch (PPO, value, BC, MIM, discriminator).
#include "learner/losses.h"

#include <cmath>
#include <functional>

#include "model/critic.h"
#include "model/discriminator.h"
#include "model/team_policy.h"
#include "tests/model/model_test_util.h"

namespace mixture::learner {
namespace {

using test_util::RandomActions;
using test_util::RandomObs;
using test_util::Spec;

TEST(LossesTest, PpoClipsTheRatio) {
  // One agent, two steps; normalised advantages are exactly [1, -1].
  const torch::Tensor adv = torch::tensor({3.0f, 1.0f}).view({2, 1});
  const torch::Tensor old_lp = torch::zeros({2, 1});
  const torch::Tensor lp = torch::full({2, 1}, std::log(1.5f));
  // min(1.5, 1.2) * 1 = 1.2 and min(-1.5, -1.2) = -1.5: loss = -(1.2 - 1.5) / 2.
  EXPECT_NEAR(PpoPolicyLoss(lp, old_lp, adv).item<float>(), 0.15, 1e-6);
  const torch::Tensor a = NormalizeAdvantages(adv);
  EXPECT_NEAR(a[0][0].item<float>(), 1.0, 1e-6);
  EXPECT_NEAR(a[1][0].item<float>(), -1.0, 1e-6);
}

TEST(LossesTest, MasksIgnorePaddedSteps) {
  const torch::Tensor lp = torch::tensor({-1.0f, -3.0f, -100.0f, -2.0f}).view({2, 2, 1});
  const torch::Tensor mask = torch::tensor({1.0f, 1.0f, 0.0f, 1.0f}).view({2, 2});
  EXPECT_NEAR(BcLoss(lp, mask).item<float>(), 2.0, 1e-6);
  const torch::Tensor adv = torch::tensor({1.0f, 3.0f, 1000.0f, 5.0f}).view({2, 2, 1});
  const torch::Tensor a = NormalizeAdvantages(adv, mask);  // mean 3, population std sqrt(8/3)
  EXPECT_NEAR(a[0][0][0].item<float>(), -2.0 / std::sqrt(8.0 / 3.0), 1e-5);
  EXPECT_NEAR(ValueLoss(lp, torch::zeros_like(lp), mask).item<float>(), 14.0 / 3.0, 1e-5);
}

TEST(LossesTest, DiscriminatorLossAtChance) {
  const torch::Tensor zeros = torch::zeros({5, 3});
  EXPECT_NEAR(DiscriminatorLoss(zeros, zeros).item<float>(), 2 * std::log(2.0), 1e-6);
}

TEST(LossesTest, TensorGaeMatchesGolden) {
  const torch::Tensor r = torch::tensor({1.0f, 0.0f, 2.0f}).view({3, 1, 1});
  const torch::Tensor v = torch::tensor({0.5f, 0.2f, 0.1f}).view({3, 1, 1});
  const torch::Tensor d = torch::tensor({false, false, true}).view({3, 1});
  const auto [adv, targets] = ComputeGae(r, v, d, 0.99, 0.5);
  EXPECT_TRUE(torch::allclose(adv.flatten(), torch::tensor({1.113552f, 0.8395f, 1.9f})));
  EXPECT_TRUE(torch::allclose(targets.flatten(), torch::tensor({1.613552f, 1.0395f, 2.0f})));
}

// Takes 50 Adam steps on `loss` and returns (first, last) values.
std::pair<float, float> Optimise(std::vector<torch::Tensor> params,
                                 const std::function<torch::Tensor()>& loss, double lr = 1e-3) {
  torch::optim::Adam adam(params, torch::optim::AdamOptions(lr));
  float first = 0, last = 0;
  for (int step = 0; step < 50; ++step) {
    adam.zero_grad();
    const torch::Tensor l = loss();
    l.backward();
    adam.step();
    (step == 0 ? first : last) = l.item<float>();
  }
  return {first, last};
}

struct Batch {
  torch::Tensor obs, actions, messages, mask;
};

Batch FixedBatch(const core::TeamLayout& layout, int64_t t, int64_t b) {
  const auto acts = RandomActions(layout, {t, b});
  Batch batch{RandomObs(layout, {t, b}), acts.actions, acts.messages, torch::ones({t, b})};
  batch.mask[t - 1][0] = 0;  // one padded step
  return batch;
}

TEST(LossesTest, PpoLossDecreases) {
  torch::manual_seed(1);
  const auto spec = Spec("fc_easy");
  model::TeamPolicy policy(*spec, core::ReferenceModelConfig(core::Method::kMixture, true));
  const Batch batch = FixedBatch(policy.layout(), 8, 8);
  const torch::Tensor h0 = policy.InitialHidden(8);
  const torch::Tensor old_lp =
      policy.LogProb(policy.Forward(batch.obs, h0).logits, batch.actions, batch.messages).detach();
  const torch::Tensor adv = torch::randn(old_lp.sizes());
  const auto [first, last] = Optimise(policy.parameters(), [&] {
    const model::PolicyOutput out = policy.Forward(batch.obs, h0);
    const torch::Tensor lp = policy.LogProb(out.logits, batch.actions, batch.messages);
    return PpoPolicyLoss(lp, old_lp, adv, batch.mask);
  });
  std::printf("PPO loss %.5f -> %.5f\n", first, last);
  EXPECT_LT(last, first - 0.05);
}

TEST(LossesTest, ValueLossDecreases) {
  torch::manual_seed(2);
  const auto spec = Spec("pcp_medium");
  core::ModelConfig config = core::ReferenceModelConfig(core::Method::kMixture, false);
  config.hidden = 64;
  model::Critic critic(*spec, config);
  const Batch batch = FixedBatch(critic.layout(), 8, 8);
  const torch::Tensor targets = torch::randn({8, 8, critic.layout().num_agents()});
  const auto [first, last] = Optimise(critic.parameters(), [&] {
    return ValueLoss(critic.Forward(batch.obs, batch.actions, batch.messages), targets, batch.mask);
  });
  std::printf("value loss %.5f -> %.5f\n", first, last);
  EXPECT_LT(last, 0.9 * first);
}

TEST(LossesTest, BcLossDecreases) {
  torch::manual_seed(3);
  const auto spec = Spec("pp_medium");
  core::ModelConfig config = core::ReferenceModelConfig(core::Method::kMaGail, false);  // with the comm wrapper
  config.hidden = 64;
  model::TeamPolicy policy(*spec, config);
  const Batch batch = FixedBatch(policy.layout(), 8, 8);
  const torch::Tensor h0 = policy.InitialHidden(8);
  const auto [first, last] = Optimise(policy.parameters(), [&] {
    const model::PolicyOutput out = policy.Forward(batch.obs, h0);
    return BcLoss(policy.LogProb(out.logits, batch.actions, batch.messages), batch.mask);
  });
  std::printf("BC loss %.5f -> %.5f\n", first, last);
  EXPECT_LT(last, first - 1.0);  // random targets over 6 agents x (26 messages, 5 actions)
}

TEST(LossesTest, MimLossDecreases) {
  for (bool easy : {true, false}) {
    torch::manual_seed(4);
    const auto spec = Spec(easy ? "fc_easy" : "fc_medium");
    core::ModelConfig config = core::ReferenceModelConfig(core::Method::kMixture, easy);
    config.hidden = 64;
    config.lambda_mim = 1.0;
    model::TeamPolicy policy(*spec, config);
    const Batch batch = FixedBatch(policy.layout(), 8, 8);
    const torch::Tensor h0 = policy.InitialHidden(8);
    const auto [first, last] = Optimise(policy.parameters(), [&] {
      return policy.MimLoss(policy.Forward(batch.obs, h0), batch.mask);
    });
    std::printf("MIM (%s) loss %.5f -> %.5f\n", easy ? "mlp" : "attention", first, last);
    EXPECT_LT(last, 0.5 * first);
  }
}

TEST(LossesTest, DiscriminatorLossDecreases) {
  for (core::DiscriminatorKind kind : {core::DiscriminatorKind::kMixed, core::DiscriminatorKind::kLocal}) {
    torch::manual_seed(5);
    const auto spec = Spec("fc_medium");
    core::ModelConfig config = core::ReferenceModelConfig(core::Method::kMixture, false);
    config.discriminator = kind;
    model::Discriminator disc(*spec, config);
    const core::TeamLayout& layout = disc.layout();
    const auto pol = RandomActions(layout, {128});
    const auto exp = RandomActions(layout, {128});
    const torch::Tensor pol_obs = RandomObs(layout, {128});
    const torch::Tensor exp_obs = RandomObs(layout, {128}) * 0.5 + 0.5;
    const auto [first, last] = Optimise(disc.parameters(), [&] {
      return DiscriminatorLoss(disc.Logits(pol_obs, pol.actions),
                               disc.Logits(exp_obs, exp.actions));
    });
    std::printf("discriminator loss %.5f -> %.5f\n", first, last);
    EXPECT_LT(last, 0.8 * first);
  }
}

}  // namespace
}  // namespace mixture::learner
