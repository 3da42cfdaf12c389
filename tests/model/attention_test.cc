// Attention pieces: equality with PyTorch's MultiheadAttention, permutation equivariance of the
// attention communication, and the optimised MIM reverse attention against the naive version.
#include "model/layers.h"
#include "model/reverse_models.h"
#include "model/team_policy.h"
#include "tests/model/model_test_util.h"

namespace mixture::learner {
namespace {

using test_util::PermuteAgents;
using test_util::PermuteObs;
using test_util::RandomObs;
using test_util::Spec;

TEST(AttentionTest, MatchesTorchMultiheadAttention) {
  torch::NoGradGuard no_grad;
  const int64_t e = 16, l = 5, b = 3;
  model::MultiHeadAttention mine(e, 2);
  torch::nn::MultiheadAttention ref(torch::nn::MultiheadAttentionOptions(e, 2));
  ref->in_proj_weight.copy_(mine->in_proj_weight);
  ref->in_proj_bias.copy_(torch::randn({3 * e}));
  mine->in_proj_bias.copy_(ref->in_proj_bias);
  ref->out_proj->weight.copy_(mine->out_proj->weight);
  ref->out_proj->bias.copy_(torch::randn({e}));
  mine->out_proj->bias.copy_(ref->out_proj->bias);
  const torch::Tensor x = torch::randn({b, l, e});
  const torch::Tensor seq_first = x.transpose(0, 1);  // [L, B, E]
  const torch::Tensor want = std::get<0>(ref->forward(seq_first, seq_first, seq_first));
  EXPECT_TRUE(torch::allclose(mine->forward(x), want.transpose(0, 1), 1e-5, 1e-6));
}

// Within-class permutation of the agents of fc_hard: perception 0..5 reversed, action 6..9
// rotated.
const std::vector<int64_t> kPerm = {5, 4, 3, 2, 1, 0, 7, 8, 9, 6};

TEST(AttentionTest, AttentionCommIsPermutationEquivariant) {
  torch::NoGradGuard no_grad;
  const auto spec = Spec("fc_hard");
  for (core::CommKind comm : {core::CommKind::kNone, core::CommKind::kAttention}) {
    core::ModelConfig config;
    config.hidden = 32;
    config.comm = comm;
    model::TeamPolicy policy(*spec, config);
    const core::TeamLayout& layout = policy.layout();
    const torch::Tensor obs = RandomObs(layout, {3, 4});
    const torch::Tensor h0 = torch::randn({4, layout.num_agents(), 32});
    const model::PolicyOutput a = policy.Forward(obs, h0);
    const model::PolicyOutput b =
        policy.Forward(PermuteObs(layout, obs, kPerm), PermuteAgents(h0, 1, kPerm));
    // Outputs of permuted inputs are the permuted outputs.
    for (int c = 0; c < layout.num_classes(); ++c) {
      const core::ClassLayout& cl = layout.cls(c);
      std::vector<int64_t> local;
      for (int k = 0; k < cl.count; ++k)
        local.push_back(kPerm[cl.first_agent + k] - cl.first_agent);
      EXPECT_TRUE(torch::allclose(PermuteAgents(a.logits[c], 2, local), b.logits[c], 1e-5, 1e-6));
      EXPECT_TRUE(
          torch::allclose(PermuteAgents(a.embeddings[c], 2, local), b.embeddings[c], 1e-5, 1e-6));
    }
    EXPECT_TRUE(torch::allclose(PermuteAgents(a.hidden, 1, kPerm), b.hidden, 1e-5, 1e-6));
  }
}

// The per-agent reference evaluation of §5.6: N (or N - 1) shared tokens plus the agent's own
// query token, full self-attention, output at the last token.
std::vector<torch::Tensor> NaivePredict(model::AttentionReverseModel& rm, const core::TeamLayout& layout,
                                        const model::PolicyOutput& out) {
  const torch::Tensor shared = rm.SharedTokens(out.logits, out.embeddings);  // [T, B, N, H]
  std::vector<torch::Tensor> predicted;
  for (int c = 0; c < layout.num_classes(); ++c) {
    const core::ClassLayout& cl = layout.cls(c);
    std::vector<torch::Tensor> agents;
    for (int k = 0; k < cl.count; ++k) {
      const int i = cl.first_agent + k;
      torch::Tensor tokens = shared;
      if (!rm.include_self()) {
        tokens = torch::cat(
            {shared.narrow(2, 0, i), shared.narrow(2, i + 1, layout.num_agents() - i - 1)}, 2);
      }
      const torch::Tensor query = rm.QueryTokens(out.logits[c].narrow(2, k, 1), c);
      const torch::Tensor y = rm.attention(c)->forward(torch::cat({tokens, query}, 2));
      agents.push_back(rm.Output(y.select(2, -1)));
    }
    predicted.push_back(torch::stack(agents, 2));
  }
  return predicted;
}

TEST(AttentionTest, OptimisedReverseAttentionEqualsNaive) {
  // Fixed draws: with unseeded ones a float32 gradient near zero missed the tolerance about
  // once in a hundred runs (CI, 2026-12-18); the absolute tolerance covers the summation-order
  // rounding of gradients summed over 4 x 3 x N terms.
  torch::manual_seed(20261218);
  for (const char* preset : {"pcp_medium", "fc_hard"}) {
    for (bool include_self : {true, false}) {
      core::ModelConfig config = core::ReferenceModelConfig(core::Method::kMixture, false);
      config.hidden = 32;
      config.mim_include_self = include_self;
      model::TeamPolicy policy(*Spec(preset), config);
      model::AttentionReverseModel* rm = policy.attention_reverse_model();
      ASSERT_NE(rm, nullptr);
      const model::PolicyOutput out =
          policy.Forward(RandomObs(policy.layout(), {4, 3}), policy.InitialHidden(3));
      const auto fast = rm->Predict(out.logits, out.embeddings);
      const auto naive = NaivePredict(*rm, policy.layout(), out);
      torch::Tensor fast_sum = torch::zeros({}), naive_sum = torch::zeros({});
      for (size_t c = 0; c < fast.size(); ++c) {
        EXPECT_TRUE(torch::allclose(fast[c], naive[c], 1e-5, 1e-6)) << preset << include_self;
        const torch::Tensor w = torch::randn(fast[c].sizes());
        fast_sum = fast_sum + (fast[c] * w).sum();
        naive_sum = naive_sum + (naive[c] * w).sum();
      }
      // Same gradients for every parameter.
      const auto params = policy.parameters();
      const auto g_fast = torch::autograd::grad({fast_sum}, params, {}, true, false, true);
      const auto g_naive = torch::autograd::grad({naive_sum}, params, {}, true, false, true);
      for (size_t k = 0; k < params.size(); ++k) {
        ASSERT_EQ(g_fast[k].defined(), g_naive[k].defined());
        if (g_fast[k].defined()) {
          EXPECT_TRUE(torch::allclose(g_fast[k], g_naive[k], 1e-4, 1e-5))
              << preset << include_self << " parameter " << k << ": largest difference "
              << (g_fast[k] - g_naive[k]).abs().max().item<float>();
        }
      }
    }
  }
}

TEST(AttentionTest, ExcludingSelfChangesTheLoss) {
  torch::manual_seed(3);
  core::ModelConfig config = core::ReferenceModelConfig(core::Method::kMixture, false);
  config.hidden = 32;
  model::TeamPolicy with_self(*Spec("fc_medium"), config);
  config.mim_include_self = false;
  torch::manual_seed(3);
  model::TeamPolicy without_self(*Spec("fc_medium"), config);
  const torch::Tensor obs = RandomObs(with_self.layout(), {2, 2});
  const float a =
      with_self.MimLoss(with_self.Forward(obs, with_self.InitialHidden(2))).item<float>();
  const float b =
      without_self.MimLoss(without_self.Forward(obs, without_self.InitialHidden(2))).item<float>();
  EXPECT_NE(a, b);
}

}  // namespace
}  // namespace mixture::learner
