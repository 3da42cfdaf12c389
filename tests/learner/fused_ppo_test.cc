// The fused PPO pass (learner/fused_ppo.h) against the LibTorch autograd path it replaces: on
// random minibatches with segments of every length (so padded steps and the longest-first
// reordering are exercised) and ratios on both sides of the clip, every method and preset it
// supports gives the same three losses and the same gradient for every policy and critic
// parameter, up to float rounding.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <string>
#include <thread>
#include <tuple>
#include <vector>

#include "model/critic.h"
#include "model/discriminator.h"
#include "learner/fused_ppo.h"
#include "learner/losses.h"
#include "model/team_policy.h"
#include "learner/threads.h"
#include "core/trainer_config.h"
#include "tests/model/model_test_util.h"

namespace mixture::learner {
namespace {

using test_util::RandomActions;
using test_util::RandomObs;
using test_util::Spec;

struct Case {
  std::string preset;
  core::Method method;
  bool detach_target = false;
  bool permute = true;
  bool attention = false;      // attention communication and reverse model at width 64
  bool include_self = true;    // Q4 (attention reverse model)
  int threads = 2;             // update_threads: the minibatch split over this many threads
  // With `attention`: the heads of the communication and of the reverse attention, the
  // communication's LayerNorm, and the MLP reverse model instead (MLPAttentionMIMAgents).
  int heads = 2;
  bool layer_norm = true;
  bool mlp_reverse = false;
  // Observations mostly zero, as the environments' (binary vision grids): the first layers of
  // the encoders, the critic and the discriminator then sum their nonzeros only
  // (kernels/sparse_rows.h).
  bool sparse_obs = false;
};

std::string Name(const testing::TestParamInfo<Case>& info) {
  return info.param.preset + "_" + core::MethodName(info.param.method) +
         (info.param.detach_target ? "_detached" : "") + (info.param.permute ? "" : "_sorted") +
         (info.param.attention ? "_attention" : "") + (info.param.include_self ? "" : "_noself") +
         (info.param.threads == 2 ? "" : "_t" + std::to_string(info.param.threads)) +
         (info.param.heads == 2 ? "" : "_h" + std::to_string(info.param.heads)) +
         (info.param.layer_norm ? "" : "_nonorm") + (info.param.mlp_reverse ? "_mlpreverse" : "") +
         (info.param.sparse_obs ? "_sparseobs" : "");
}

// Observations with ~8 % nonzeros (most of them 1, some other values), as the environments'
// vision grids; RandomObs's are dense.
torch::Tensor SparseObs(const core::TeamLayout& layout, const std::vector<int64_t>& leading) {
  const torch::Tensor u = RandomObs(layout, leading);
  return torch::where(u < 0.06, torch::ones_like(u), torch::where(u < 0.08, u * 10.0, torch::zeros_like(u)));
}

class FusedPpoTest : public testing::TestWithParam<Case> {};

// [L, B] mask of segments with the given lengths (prefix of each column).
torch::Tensor PrefixMask(const std::vector<int64_t>& lengths, int64_t L) {
  torch::Tensor mask = torch::zeros({L, static_cast<int64_t>(lengths.size())});
  for (size_t b = 0; b < lengths.size(); ++b) mask.narrow(1, b, 1).narrow(0, 0, lengths[b]).fill_(1.0f);
  return mask;
}

// The step arrays of a FusedBatch ([L, B, ...] contiguous tensors; msg may be undefined).
FusedBatch Steps(int64_t L, int64_t B, const torch::Tensor& obs, const torch::Tensor& actions,
                 const torch::Tensor& msg, const torch::Tensor& h0) {
  FusedBatch batch;
  batch.L = L;
  batch.B = B;
  batch.obs = obs.data_ptr<float>();
  batch.actions = actions.data_ptr<int64_t>();
  batch.messages = msg.defined() ? msg.data_ptr<int64_t>() : nullptr;
  batch.h0 = h0.data_ptr<float>();
  return batch;
}

TEST_P(FusedPpoTest, LossesAndGradientsMatchAutograd) {
  model::SetComputeThreads(1);
  const Case& tc = GetParam();
  auto spec = Spec(tc.preset);
  core::TrainerConfig config = *core::ReferenceTrainerConfig(tc.preset, tc.method);
  config.model.mim_detach_target = tc.detach_target;
  config.model.permute_within_classes = tc.permute;
  config.model.mim_include_self = tc.include_self;
  config.update_threads = tc.threads;
  if (tc.attention) {
    config.model.comm = core::CommKind::kAttention;
    config.model.mim = tc.mlp_reverse ? core::MimKind::kMlp : core::MimKind::kAttention;
    config.model.comm_heads = config.model.reverse_heads = tc.heads;
    config.model.comm_layer_norm = tc.layer_norm;
    if (config.model.lambda_mim == 0) config.model.lambda_mim = 0.1;  // a method without MIM given one
    ASSERT_TRUE(core::ValidateTrainerConfig(config).ok()) << core::ValidateTrainerConfig(config).ToString();
  }
  ASSERT_TRUE(FusedPpo::Supports(config));
  torch::manual_seed(3);
  model::TeamPolicy policy(*spec, config.model, 5);
  model::Critic critic(*spec, config.model, 6);
  FusedPpo fused(policy, critic, config);
  const core::TeamLayout& layout = policy.layout();
  const int64_t L = 8, B = 8, N = layout.num_agents(), H = config.model.hidden;

  // Segment lengths 8, 1, 5, 8, 3, 7, 2, 6: every step count, longest not first.
  const std::vector<int64_t> lengths = {8, 1, 5, 8, 3, 7, 2, 6};
  const torch::Tensor mask = PrefixMask(lengths, L);
  const auto observations = [&tc, &layout](const std::vector<int64_t>& leading) {
    return tc.sparse_obs ? SparseObs(layout, leading) : RandomObs(layout, leading);
  };
  const torch::Tensor obs = observations({L, B});
  const auto team = RandomActions(layout, {L, B});
  const torch::Tensor h0 = torch::randn({B, N, H}) * 0.5;
  const torch::Tensor adv = torch::randn({L, B, N});
  const torch::Tensor tgt = torch::randn({L, B, N});
  torch::Tensor old_lp;
  {
    torch::NoGradGuard no_grad;
    policy.Seed(11);
    const model::PolicyOutput out = policy.Forward(obs, h0);
    // Ratios exp(N(0, 0.3)): a good share falls outside [0.8, 1.2].
    old_lp = policy.LogProb(out.logits, team.actions, team.messages) + 0.3 * torch::randn({L, B, N});
  }

  // Autograd, exactly the terms of Learner::Impl::PpoUpdate.
  policy.Seed(21);
  critic.Seed(22);
  policy.zero_grad();
  critic.zero_grad();
  const model::PolicyOutput out = policy.Forward(obs, h0);
  const torch::Tensor pl = PpoPolicyLoss(policy.LogProb(out.logits, team.actions, team.messages),
                                         old_lp, adv, mask, config.clip);
  const torch::Tensor vl = ValueLoss(critic.Forward(obs, team.actions, team.messages), tgt, mask);
  const torch::Tensor mim = policy.MimLoss(out, mask);
  // The combined trainer (medium / hard) adds bc_weight * BcLoss of a demonstration batch.
  const bool with_bc = config.combined && config.bc_weight > 0;
  const std::vector<int64_t> bc_lengths = {8, 3, 8, 1, 6, 8, 2, 8};
  const torch::Tensor bc_mask = PrefixMask(bc_lengths, L);
  const torch::Tensor bc_obs = observations({L, B});
  const auto bc_team = RandomActions(layout, {L, B});
  const torch::Tensor bc_h0 = torch::randn({B, N, H}) * 0.5;
  torch::Tensor total = pl + config.value_coef * vl + mim, bl, bc_hidden;
  if (with_bc) {
    const model::PolicyOutput bc_out = policy.Forward(bc_obs, bc_h0);
    bl = BcLoss(policy.LogProb(bc_out.logits, bc_team.actions, bc_team.messages), bc_mask);
    total = total + config.bc_weight * bl;
    bc_hidden = bc_out.hidden.detach();
  }
  total.backward();
  std::vector<torch::Tensor> params = policy.parameters();
  for (const auto& p : critic.parameters()) params.push_back(p);
  std::vector<torch::Tensor> expected;
  for (const auto& p : params) {
    expected.push_back(p.grad().defined() ? p.grad().clone() : torch::zeros_like(p));
  }

  const torch::Tensor msg = team.messages.defined() ? team.messages.contiguous() : torch::Tensor();
  FusedBatch batch = Steps(L, B, obs, team.actions, msg, h0);
  batch.old_log_probs = old_lp.data_ptr<float>();
  batch.targets = tgt.data_ptr<float>();
  batch.mask = mask.data_ptr<float>();
  const torch::Tensor bc_msg = bc_team.messages.defined() ? bc_team.messages.contiguous() : torch::Tensor();
  FusedBatch demo = Steps(L, B, bc_obs, bc_team.actions, bc_msg, bc_h0);
  demo.lengths = bc_lengths.data();
  torch::Tensor final_hidden = torch::empty({B, N, H});
  // A stale minibatch first (other advantages; with BC, its gradient left unsummed in the
  // helpers' buffers): the real one below must replace all of it.
  const torch::Tensor stale_adv = -2.0 * adv;
  batch.advantages = stale_adv.data_ptr<float>();
  fused.Run(batch);
  if (with_bc) fused.RunBc(demo, config.bc_weight, final_hidden.data_ptr<float>());

  policy.Seed(21);
  critic.Seed(22);
  policy.zero_grad();
  critic.zero_grad();
  batch.advantages = adv.data_ptr<float>();
  const FusedLosses losses = fused.Run(batch);
  if (with_bc) {
    const FusedLosses bc_losses = fused.RunBc(demo, config.bc_weight, final_hidden.data_ptr<float>());
    EXPECT_NEAR(bc_losses.policy, bl.item<double>(), 1e-5 * (1 + std::abs(bl.item<double>())));
    // Full-length segments end where the autograd forward ends (the state BcSampler carries).
    for (int64_t b = 0; b < B; ++b) {
      if (bc_lengths[b] == L) {
        EXPECT_TRUE(torch::allclose(final_hidden[b], bc_hidden[b], 1e-5, 1e-6)) << "segment " << b;
      }
    }
  }

  EXPECT_NEAR(losses.policy, pl.item<double>(), 1e-5 * (1 + std::abs(pl.item<double>())));
  EXPECT_NEAR(losses.value, vl.item<double>(), 1e-5 * (1 + std::abs(vl.item<double>())));
  EXPECT_NEAR(losses.mim, mim.item<double>(), 1e-5 * (1 + std::abs(mim.item<double>())));
  if (config.model.mim == core::MimKind::kMlp) {
    EXPECT_GT(mim.item<double>(), 0.0);
  }

  // The helpers' shares added in, and the norm the clip uses.
  const double norm_sq = fused.SumGradients();
  double want_sq = 0.0;
  for (const torch::Tensor& g : expected) want_sq += g.square().sum().item<double>();
  EXPECT_NEAR(norm_sq, want_sq, 1e-3 * want_sq);
  int nonzero = 0;
  for (size_t j = 0; j < params.size(); ++j) {
    ASSERT_TRUE(params[j].grad().defined()) << "parameter " << j << " has no gradient";
    const torch::Tensor got = params[j].grad();
    const double scale = expected[j].abs().max().item<double>();
    const double err = (got - expected[j]).abs().max().item<double>();
    EXPECT_LE(err, 2e-4 * scale + 1e-7)
        << "parameter " << j << " " << params[j].sizes() << ": max |error| " << err
        << " against max |gradient| " << scale;
    nonzero += scale > 0 ? 1 : 0;
  }
  // Every parameter the losses reach gets a gradient (all of them, for these models).
  EXPECT_EQ(nonzero, static_cast<int>(params.size()));

  // Values over a whole rollout ([T, E] rows, more than one pass of the fused loop).
  const torch::Tensor many_obs = observations({300, 5});
  const auto many = RandomActions(layout, {300, 5});
  torch::Tensor want;
  {
    torch::NoGradGuard no_grad;
    critic.Seed(31);
    want = critic.Forward(many_obs, many.actions, many.messages);
  }
  critic.Seed(31);
  torch::Tensor got = torch::empty({300, 5, N});
  const torch::Tensor many_msg = many.messages.defined() ? many.messages.contiguous() : torch::Tensor();
  fused.Values(1500, many_obs.data_ptr<float>(), many.actions.data_ptr<int64_t>(),
               many_msg.defined() ? many_msg.data_ptr<int64_t>() : nullptr, got.data_ptr<float>());
  EXPECT_TRUE(torch::allclose(got, want, 1e-5, 1e-6))
      << "max |error| " << (got - want).abs().max().item<double>();
}

INSTANTIATE_TEST_SUITE_P(
    Models, FusedPpoTest,
    testing::Values(Case{"pp_easy", core::Method::kMixture}, Case{"pcp_easy", core::Method::kMixture},
                    Case{"fc_easy", core::Method::kMixture}, Case{"pp_easy", core::Method::kMixture, true},
                    Case{"pcp_easy", core::Method::kMixture, false, false},
                    Case{"pp_easy", core::Method::kMaGail}, Case{"fc_easy", core::Method::kMarl},
                    Case{"pcp_easy", core::Method::kNcMaGail},
                    Case{"pcp_easy", core::Method::kMixture, false, true, true},
                    Case{"fc_easy", core::Method::kMixture, true, true, true, false},
                    Case{"pp_medium", core::Method::kMixture}, Case{"fc_medium", core::Method::kMixture},
                    // One thread (the whole minibatch on the caller), an uneven split, and
                    // more threads than segments (idle workers).
                    Case{"pp_easy", core::Method::kMixture, false, true, false, true, 1},
                    Case{"fc_easy", core::Method::kMixture, false, true, true, true, 1},
                    Case{"fc_easy", core::Method::kMixture, false, true, true, true, 3},
                    Case{"pp_easy", core::Method::kMaGail, false, true, false, true, 9},
                    Case{"pp_medium", core::Method::kMixture, false, true, false, true, 1},
                    Case{"fc_medium", core::Method::kMixture, false, true, false, true, 3},
                    // Architecture by config: 1 and 4 heads, no LayerNorm, the MLP reverse model
                    // on attention, and a method without learned communication given both.
                    Case{"pcp_easy", core::Method::kMixture, false, true, true, true, 2, 1, false},
                    Case{"fc_easy", core::Method::kMixture, false, true, true, true, 2, 4, true},
                    Case{"pp_easy", core::Method::kMixture, true, true, true, false, 1, 4, false},
                    Case{"pp_easy", core::Method::kMixture, false, true, true, true, 2, 2, true, true},
                    Case{"pcp_easy", core::Method::kMaGail, false, true, true, true, 2, 4, false},
                    Case{"pp_medium", core::Method::kMixture, false, true, true, true, 3, 4, false},
                    Case{"fc_medium", core::Method::kMixture, false, true, true, true, 2, 1, true, true},
                    // Sparse observations: the critic's, the encoders' (and the BC term's)
                    // first layers over nonzeros; with messages (MA-GAIL's one-hot slots).
                    Case{"pp_medium", core::Method::kMixture, false, true, false, true, 2, 2, true, false, true},
                    Case{"fc_medium", core::Method::kMixture, false, true, false, true, 1, 2, true, false, true},
                    Case{"pp_easy", core::Method::kMixture, false, true, false, true, 2, 2, true, false, true},
                    Case{"pcp_easy", core::Method::kMaGail, false, true, false, true, 3, 2, true, false, true}),
    Name);

// The discriminator without autograd: rewards log D and the gradient of DiscriminatorLoss of
// a policy and an expert batch, both kinds, with and without messages.
TEST(FusedDiscriminatorTest, RewardsAndGradientsMatchAutograd) {
  // Dense and mostly-zero observations (the latter through the sparse first layer).
  for (const auto& [preset, method, sparse] : std::vector<std::tuple<std::string, core::Method, bool>>{
           {"fc_easy", core::Method::kMixture, false}, {"pcp_easy", core::Method::kMaGail, false},
           {"pp_medium", core::Method::kMixture, false}, {"fc_easy", core::Method::kMixture, true},
           {"pcp_easy", core::Method::kMaGail, true}, {"pp_medium", core::Method::kMixture, true}}) {
    SCOPED_TRACE(preset + " " + core::MethodName(method) + (sparse ? " sparse" : ""));
    auto spec = Spec(preset);
    const core::TrainerConfig config = *core::ReferenceTrainerConfig(preset, method);
    torch::manual_seed(8);
    model::Discriminator disc(*spec, config.model, 9);
    FusedDiscriminator fused(disc);
    const core::TeamLayout& layout = disc.layout();
    const torch::Tensor obs = sparse ? SparseObs(layout, {40}) : RandomObs(layout, {40});
    const auto team = RandomActions(layout, {40});
    const torch::Tensor msg = team.messages.defined() ? team.messages.contiguous() : torch::Tensor();
    const int64_t N = layout.num_agents();
    // Rewards over all 40 rows.
    disc.Seed(1);
    const torch::Tensor want = disc.Rewards(obs, team.actions, team.messages);
    disc.Seed(1);
    torch::Tensor got = torch::empty({40, N});
    FusedDiscriminator::Steps all;
    all.count = 40;
    all.obs = obs.data_ptr<float>();
    all.actions = team.actions.data_ptr<int64_t>();
    all.messages = msg.defined() ? msg.data_ptr<int64_t>() : nullptr;
    fused.Rewards(all, got.data_ptr<float>());
    EXPECT_TRUE(torch::allclose(got, want, 1e-5, 1e-6));
    // Split over 3 threads (uneven shares of the 40 rows): the same values up to the rounding
    // of products over other row counts.
    const RunOnThreadsFn three = [](const std::function<void(int, int)>& fn) {
      std::vector<std::thread> pool;
      for (int part = 0; part < 3; ++part) pool.emplace_back(fn, part, 3);
      for (auto& t : pool) t.join();
    };
    disc.Seed(1);
    torch::Tensor split = torch::empty_like(got);
    fused.Rewards(all, split.data_ptr<float>(), &three);
    EXPECT_TRUE(torch::allclose(split, got, 1e-6, 1e-7)) << "max |error| " << (split - got).abs().max().item<double>();
    // One minibatch: policy rows 0, 2, 4, ... and expert rows 1, 3, ... through the row lists.
    std::vector<int64_t> even, odd;
    for (int64_t j = 0; j < 40; j += 2) {
      even.push_back(j);
      odd.push_back(j + 1);
    }
    const torch::Tensor ie = torch::tensor(even), io = torch::tensor(odd);
    disc.Seed(2);
    disc.zero_grad();
    const torch::Tensor pol = disc.Logits(obs.index_select(0, ie), team.actions.index_select(0, ie),
                                          msg.defined() ? msg.index_select(0, ie) : torch::Tensor());
    const torch::Tensor exp = disc.Logits(obs.index_select(0, io), team.actions.index_select(0, io),
                                          msg.defined() ? msg.index_select(0, io) : torch::Tensor());
    const torch::Tensor loss = DiscriminatorLoss(pol, exp);
    loss.backward();
    std::vector<torch::Tensor> expected;
    for (const auto& p : disc.parameters()) expected.push_back(p.grad().clone());
    disc.Seed(2);
    disc.zero_grad();
    FusedDiscriminator::Steps ps = all, es = all;
    ps.count = es.count = 20;
    ps.rows = even.data();
    es.rows = odd.data();
    const FusedDiscriminator::Stats st = fused.Gradients(ps, es);
    EXPECT_NEAR(st.loss, loss.item<double>(), 1e-5);
    EXPECT_NEAR(st.policy_prob, torch::sigmoid(pol).mean().item<double>(), 1e-6);
    EXPECT_NEAR(st.expert_prob, torch::sigmoid(exp).mean().item<double>(), 1e-6);
    const auto params = disc.parameters();
    auto expect_gradients = [&] {
      for (size_t j = 0; j < params.size(); ++j) {
        const double scale = expected[j].abs().max().item<double>();
        EXPECT_GT(scale, 0.0);
        EXPECT_LE((params[j].grad() - expected[j]).abs().max().item<double>(), 2e-4 * scale + 1e-8)
            << "parameter " << j;
      }
    };
    expect_gradients();
    // Split: the policy batch on one thread and the expert batch on another (each into its own
    // buffers, then summed), replacing the gradient above; a third thread idles.
    for (int parts : {2, 3}) {
      SCOPED_TRACE(std::to_string(parts) + " threads");
      const RunOnThreadsFn pool = [parts](const std::function<void(int, int)>& fn) {
        std::vector<std::thread> threads;
        for (int part = 0; part < parts; ++part) threads.emplace_back(fn, part, parts);
        for (auto& t : threads) t.join();
      };
      disc.Seed(2);
      const FusedDiscriminator::Stats split_st = fused.Gradients(ps, es, &pool);
      EXPECT_NEAR(split_st.loss, st.loss, 1e-9);
      EXPECT_EQ(split_st.policy_prob, st.policy_prob);
      EXPECT_EQ(split_st.expert_prob, st.expert_prob);
      expect_gradients();
    }
  }
}

// The critic values used for GAE, on the medium critic (hidden 256, attention models).
TEST(FusedCriticValuesTest, MatchesCriticForwardAtMedium) {
  for (const auto& [preset, sparse] : std::vector<std::pair<std::string, bool>>{
           {"pp_medium", false}, {"fc_medium", false}, {"pp_medium", true}, {"fc_medium", true}}) {
    auto spec = Spec(preset);
    const core::TrainerConfig config = *core::ReferenceTrainerConfig(preset, core::Method::kMixture);
    torch::manual_seed(12);
    model::Critic critic(*spec, config.model, 13);
    const core::TeamLayout& layout = critic.layout();
    const torch::Tensor obs = sparse ? SparseObs(layout, {70, 3}) : RandomObs(layout, {70, 3});
    const auto team = RandomActions(layout, {70, 3});
    const torch::Tensor msg = team.messages.defined() ? team.messages.contiguous() : torch::Tensor();
    torch::Tensor want;
    {
      torch::NoGradGuard no_grad;
      critic.Seed(4);
      want = critic.Forward(obs, team.actions, team.messages);
    }
    critic.Seed(4);
    torch::Tensor got = torch::empty_like(want);
    FusedCriticValues(critic, 210, obs.data_ptr<float>(), team.actions.data_ptr<int64_t>(),
                      msg.defined() ? msg.data_ptr<int64_t>() : nullptr, got.data_ptr<float>());
    EXPECT_TRUE(torch::allclose(got, want, 1e-5, 1e-6)) << preset << (sparse ? " sparse" : "");
  }
}

// The fused rollout step (every communication kind): the next hidden state and the
// log-probabilities are those of the LibTorch forward pass, and the draws follow its softmax (frequencies over 4000 copies of one
// step, head weights scaled up so the distribution is far from uniform).
TEST(FusedSamplerTest, SamplesTheForwardPassDistribution) {
  for (const auto& [preset, method] : std::vector<std::pair<std::string, core::Method>>{
           {"pp_easy", core::Method::kMixture}, {"pcp_easy", core::Method::kMaGail}, {"fc_easy", core::Method::kMixture},
           {"pp_medium", core::Method::kMixture}, {"pcp_easy", core::Method::kBcDc}}) {
    SCOPED_TRACE(preset + " " + core::MethodName(method));
    auto spec = Spec(preset);
    const core::ModelConfig model = core::ReferenceTrainerConfig(preset, method)->model;
    torch::manual_seed(14);
    model::TeamPolicy policy(*spec, model, 15);
    const core::TeamLayout& layout = policy.layout();
    {
      torch::NoGradGuard no_grad;
      for (int c = 0; c < layout.num_classes(); ++c) policy.head(c)->weight.mul_(3000.0);
    }
    const int64_t B = 4000, N = layout.num_agents();
    const torch::Tensor obs = RandomObs(layout, {1}).expand({B, layout.team_obs_size()}).contiguous();
    const torch::Tensor hidden = (torch::randn({1, N, model.hidden}) * 0.5).expand({B, N, model.hidden}).contiguous();
    policy.Seed(3);
    const model::SampledActions s = policy.Sample(obs, hidden);
    policy.Seed(3);
    model::PolicyOutput out;
    {
      torch::NoGradGuard no_grad;
      out = policy.Forward(obs.unsqueeze(0), hidden);
    }
    EXPECT_TRUE(torch::allclose(s.hidden, out.hidden, 1e-5, 1e-6));
    const torch::Tensor lp = policy.LogProb(out.logits, s.actions.unsqueeze(0),
                                            s.messages.defined() ? s.messages.unsqueeze(0) : torch::Tensor())
                                 .squeeze(0);
    EXPECT_TRUE(torch::allclose(s.log_probs, lp, 1e-4, 1e-5));
    // Agent 0's action frequencies against its softmax.
    const core::ClassLayout& cl = layout.cls(0);
    const torch::Tensor probs =
        torch::softmax(out.logits[0][0][0][0].narrow(0, layout.comm_size(), cl.num_actions), 0);
    double max_prob = 0;
    for (int a = 0; a < cl.num_actions; ++a) {
      const double freq = s.actions.select(1, 0).eq(a).sum().item<double>() / B;
      const double p = probs[a].item<double>();
      max_prob = std::max(max_prob, p);
      EXPECT_NEAR(freq, p, 0.035) << "action " << a;
    }
    EXPECT_GT(max_prob, 0.3);  // the check is not against a near-uniform distribution
  }
}

TEST(FusedPpoSupport, Q3AndTheSwitchUseAutograd) {
  EXPECT_TRUE(FusedPpo::Supports(*core::ReferenceTrainerConfig("fc_easy", core::Method::kMixture)));
  EXPECT_TRUE(FusedPpo::Supports(*core::ReferenceTrainerConfig("pcp_easy", core::Method::kMaGail)));
  // Medium / hard MixTURE (attention, the combined trainer's BC term inside the step).
  EXPECT_TRUE(FusedPpo::Supports(*core::ReferenceTrainerConfig("pp_medium", core::Method::kMixture)));
  // BC+DC's epochs (RunBc alone; tests/learner/backend_equivalence_test.cc), Q3 or not: it has
  // no PPO forward to take a hidden state from.
  EXPECT_TRUE(FusedPpo::Supports(*core::ReferenceTrainerConfig("pp_easy", core::Method::kBcDc)));
  core::TrainerConfig bc_q3 = *core::ReferenceTrainerConfig("pp_medium", core::Method::kBcDc);
  bc_q3.q3_bc_hidden_from_ppo = true;
  EXPECT_TRUE(FusedPpo::Supports(bc_q3));
  core::TrainerConfig q3 = *core::ReferenceTrainerConfig("fc_medium", core::Method::kMixture);
  q3.q3_bc_hidden_from_ppo = true;  // needs the PPO forward's final hidden state
  EXPECT_FALSE(FusedPpo::Supports(q3));
  core::TrainerConfig off = *core::ReferenceTrainerConfig("pp_easy", core::Method::kMixture);
  off.fused_update = false;
  EXPECT_FALSE(FusedPpo::Supports(off));
}

}  // namespace
}  // namespace mixture::learner
