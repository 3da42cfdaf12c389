// TeamPolicy, Critic and Discriminator: shapes for every preset size class and variant,
// initialisation, GRU semantics, parameter groups and counts, the MIM target (quirk Q5).
#include <cmath>
#include <cstdio>
#include <set>

#include "model/module_weights.h"
#include "model/critic.h"
#include "model/discriminator.h"
#include "core/flat_weights.h"
#include "model/team_policy.h"
#include "tests/model/model_test_util.h"

namespace mixture::learner {
namespace {

using test_util::RandomActions;
using test_util::RandomObs;
using test_util::Spec;

int64_t Count(const std::vector<torch::Tensor>& params) {
  int64_t n = 0;
  for (const auto& p : params) n += p.numel();
  return n;
}

void ExpectSizes(const torch::Tensor& t, std::vector<int64_t> want, const std::string& what) {
  EXPECT_EQ(t.sizes().vec(), want) << what;
}

// Runs every model of `config` once on random data and checks the output shapes.
void CheckShapes(const std::string& preset, const core::ModelConfig& config) {
  const auto spec = Spec(preset);
  const std::string what = preset + " comm=" + core::CommKindName(config.comm) +
                           " mim=" + core::MimKindName(config.mim) +
                           " K=" + std::to_string(config.comm_size);
  model::TeamPolicy policy(*spec, config, 1);
  const core::TeamLayout& layout = policy.layout();
  const int64_t t = 3, b = 2, n = layout.num_agents(), h = config.hidden;
  const torch::Tensor obs = RandomObs(layout, {t, b});
  const auto acts = RandomActions(layout, {t, b});
  model::PolicyOutput out = policy.Forward(obs, policy.InitialHidden(b));
  ASSERT_EQ(static_cast<int>(out.logits.size()), layout.num_classes());
  for (int c = 0; c < layout.num_classes(); ++c) {
    ExpectSizes(out.logits[c], {t, b, layout.cls(c).count, layout.cls(c).num_logits}, what);
    ExpectSizes(out.embeddings[c], {t, b, layout.cls(c).count, h}, what);
  }
  ExpectSizes(out.hidden, {b, n, h}, what);
  const torch::Tensor lp = policy.LogProb(out.logits, acts.actions, acts.messages);
  ExpectSizes(lp, {t, b, n}, what);
  EXPECT_TRUE((lp <= 0).all().item<bool>()) << what;
  const torch::Tensor mim = policy.MimLoss(out);
  EXPECT_EQ(mim.dim(), 0) << what;
  EXPECT_EQ(mim.item<float>() > 0, config.mim != core::MimKind::kNone) << what;

  const model::SampledActions s = policy.Sample(obs[0], policy.InitialHidden(b));
  ExpectSizes(s.actions, {b, n}, what);
  ExpectSizes(s.log_probs, {b, n}, what);
  ExpectSizes(s.hidden, {b, n, h}, what);
  EXPECT_EQ(s.messages.defined(), config.comm_size > 0) << what;
  for (int i = 0; i < n; ++i) {
    EXPECT_TRUE((s.actions.select(1, i) < spec->num_actions(i)).all().item<bool>()) << what;
  }
  // Fully connected comm draws a fresh permutation per call; elsewhere a re-run reproduces the
  // behaviour log-probs.
  if (config.comm != core::CommKind::kFullyConnected || !config.permute_within_classes) {
    const model::PolicyOutput again = policy.Forward(obs[0].unsqueeze(0), policy.InitialHidden(b));
    const torch::Tensor m = s.messages.defined() ? s.messages.unsqueeze(0) : torch::Tensor();
    EXPECT_TRUE(
        torch::allclose(s.log_probs, policy.LogProb(again.logits, s.actions.unsqueeze(0), m)[0]))
        << what;
  }

  model::Critic critic(*spec, config, 2);
  ExpectSizes(critic.Forward(obs, acts.actions, acts.messages), {t, b, n}, what);
  for (core::DiscriminatorKind kind : {core::DiscriminatorKind::kLocal, core::DiscriminatorKind::kMixed}) {
    core::ModelConfig dc = config;
    dc.discriminator = kind;
    model::Discriminator disc(*spec, dc, 3);
    ExpectSizes(disc.Logits(obs, acts.actions, acts.messages), {t, b, n}, what);
    EXPECT_TRUE((disc.Rewards(obs, acts.actions, acts.messages) < 0).all().item<bool>());
  }
}

TEST(ModelsTest, ShapesForEveryPresetSizeAndVariant) {
  for (const char* preset : {"pp_easy", "pcp_medium", "fc_hard"}) {
    for (core::CommKind comm : {core::CommKind::kNone, core::CommKind::kFullyConnected, core::CommKind::kAttention}) {
      for (core::MimKind mim : {core::MimKind::kNone, core::MimKind::kMlp, core::MimKind::kAttention}) {
        for (int k : {0, core::kCommSize}) {
          core::ModelConfig config;
          config.hidden = 16;
          config.comm = comm;
          config.mim = mim;
          config.lambda_mim = 0.1;
          config.comm_size = k;
          CheckShapes(preset, config);
          config.permute_within_classes = false;
          CheckShapes(preset, config);
        }
      }
    }
  }
}

TEST(ModelsTest, ReferenceConfigurations) {
  for (const char* preset : {"pp_easy", "pcp_medium", "fc_hard"}) {
    const bool easy = std::string(preset).find("easy") != std::string::npos;
    for (core::Method m :
         {core::Method::kMarl, core::Method::kBcDc, core::Method::kNcMaGail, core::Method::kMaGail, core::Method::kMixture}) {
      CheckShapes(preset, core::ReferenceModelConfig(m, easy));
    }
  }
}

TEST(ModelsTest, MixtureParameterCounts) {
  for (const char* env : {"pp", "pcp", "fc"}) {
    for (const char* size : {"easy", "medium", "hard"}) {
      const std::string preset = std::string(env) + "_" + size;
      const core::ModelConfig config =
          core::ReferenceModelConfig(core::Method::kMixture, std::string(size) == "easy");
      const auto spec = Spec(preset);
      model::TeamPolicy policy(*spec, config);
      model::Critic critic(*spec, config);
      model::Discriminator disc(*spec, config);
      const int64_t p = Count(policy.parameters()), c = Count(critic.parameters());
      std::printf(
          "MixTURE %-10s policy %8lld (core %lld, comm %lld, reverse %lld) critic %8lld "
          "policy+critic %8lld discriminator %7lld\n",
          preset.c_str(), static_cast<long long>(p),
          static_cast<long long>(Count(policy.core_parameters())),
          static_cast<long long>(Count(policy.comm_parameters())),
          static_cast<long long>(Count(policy.reverse_parameters())), static_cast<long long>(c),
          static_cast<long long>(p + c), static_cast<long long>(Count(disc.parameters())));
      if (preset == "fc_hard") {
        // §5.8: "about 2.3 M"; the exact count follows from §3 and §5.
        EXPECT_EQ(p + c, 2287885);
      }
    }
  }
}

TEST(ModelsTest, ParameterGroupsPartitionTheParameters) {
  for (bool easy : {true, false}) {
    model::TeamPolicy policy(*Spec("fc_medium"), core::ReferenceModelConfig(core::Method::kMixture, easy));
    std::set<const void*> groups;
    for (const auto& list :
         {policy.core_parameters(), policy.comm_parameters(), policy.reverse_parameters()}) {
      for (const auto& p : list) EXPECT_TRUE(groups.insert(p.data_ptr()).second);
    }
    std::set<const void*> all;
    for (const auto& p : policy.parameters()) all.insert(p.data_ptr());
    EXPECT_EQ(groups, all);
    EXPECT_EQ(policy.comm_parameters().empty(), easy);
    EXPECT_FALSE(policy.reverse_parameters().empty());
  }
}

// Largest |x| must not exceed the bound and should come close to it (U(-bound, bound)).
void ExpectUniformBound(const torch::Tensor& x, double bound, const std::string& name) {
  const double m = x.abs().max().item<double>();
  EXPECT_LE(m, bound * (1 + 1e-6)) << name;
  if (x.numel() >= 200) {
    EXPECT_GE(m, 0.95 * bound) << name;
  }
}

TEST(ModelsTest, InitialisationMatchesPyTorchDefaults) {
  torch::manual_seed(0);
  const auto spec = Spec("fc_hard");
  const int64_t h = 256;
  model::TeamPolicy policy(*spec, core::ReferenceModelConfig(core::Method::kMixture, false));
  auto p = policy.named_parameters();
  const double in_bound = 1.0 / std::sqrt(102.0), h_bound = 1.0 / std::sqrt(double(h));
  ExpectUniformBound(p["perception_encoder.weight"], in_bound, "encoder weight");
  ExpectUniformBound(p["perception_encoder.bias"], in_bound, "encoder bias");
  for (const char* g : {"weight_ih_l0", "weight_hh_l0", "bias_ih_l0", "bias_hh_l0"}) {
    ExpectUniformBound(p[std::string("action_gru.") + g], h_bound, g);
  }
  ExpectUniformBound(p["perception_head.weight"], 0.01 * h_bound, "shrunk head weight");
  ExpectUniformBound(p["perception_head.bias"], h_bound, "head bias");
  ExpectUniformBound(p["comm_attention.in_proj_weight"], std::sqrt(6.0 / (4 * h)), "in_proj");
  EXPECT_EQ(p["comm_attention.in_proj_bias"].abs().max().item<float>(), 0.0f);
  ExpectUniformBound(p["comm_attention.out_proj.weight"], h_bound, "out_proj");
  EXPECT_EQ(p["comm_attention.out_proj.bias"].abs().max().item<float>(), 0.0f);
  EXPECT_TRUE(torch::equal(p["comm_norm.weight"], torch::ones({h})));
  EXPECT_TRUE(torch::equal(p["comm_norm.bias"], torch::zeros({h})));
  ExpectUniformBound(p["mim.action_reverse_embed.weight"], 1.0 / std::sqrt(6.0 + h), "E_c");
  model::Critic critic(*spec, core::ReferenceModelConfig(core::Method::kMixture, false));
  auto q = critic.named_parameters();
  ExpectUniformBound(q["action_critic.fc0.weight"], 1.0 / std::sqrt(668.0), "critic fc0");
  ExpectUniformBound(q["action_critic.fc2.weight"], 0.01 * h_bound, "critic last weight");
  ExpectUniformBound(q["action_critic.fc2.bias"], h_bound, "critic last bias");
}

// §5.1 GRU equations written out, for one class, one agent: x [H], h [H].
torch::Tensor GruStep(torch::OrderedDict<std::string, torch::Tensor>& p, const std::string& gru,
                      const torch::Tensor& x, const torch::Tensor& h) {
  const auto wi = p[gru + ".weight_ih_l0"].chunk(3), wh = p[gru + ".weight_hh_l0"].chunk(3);
  const auto bi = p[gru + ".bias_ih_l0"].chunk(3), bh = p[gru + ".bias_hh_l0"].chunk(3);
  const auto r = torch::sigmoid(torch::mv(wi[0], x) + bi[0] + torch::mv(wh[0], h) + bh[0]);
  const auto u = torch::sigmoid(torch::mv(wi[1], x) + bi[1] + torch::mv(wh[1], h) + bh[1]);
  const auto n = torch::tanh(torch::mv(wi[2], x) + bi[2] + r * (torch::mv(wh[2], h) + bh[2]));
  return (1 - u) * n + u * h;
}

TEST(ModelsTest, ForwardMatchesTheWrittenOutEquations) {
  torch::NoGradGuard no_grad;
  const auto spec = Spec("pcp_easy");
  core::ModelConfig config;
  config.hidden = 8;
  model::TeamPolicy policy(*spec, config);
  auto p = policy.named_parameters();
  const core::TeamLayout& layout = policy.layout();
  const int64_t t = 3, b = 2;
  const torch::Tensor obs = RandomObs(layout, {t, b});
  const torch::Tensor h0 = torch::randn({b, layout.num_agents(), 8});
  const model::PolicyOutput out = policy.Forward(obs, h0);
  for (int i = 0; i < layout.num_agents(); ++i) {
    const core::ClassLayout& cl = layout.cls(layout.agent_class(i));
    const int k = i - cl.first_agent;
    for (int64_t bi = 0; bi < b; ++bi) {
      torch::Tensor h = h0[bi][i];
      for (int64_t ti = 0; ti < t; ++ti) {
        const torch::Tensor o = obs[ti][bi].narrow(0, layout.obs_offset(i), cl.obs_size);
        const torch::Tensor x = torch::relu(torch::mv(p[cl.name + "_encoder.weight"], o) +
                                            p[cl.name + "_encoder.bias"]);
        h = GruStep(p, cl.name + "_gru", x, h);
        const torch::Tensor logits =
            torch::mv(p[cl.name + "_head.weight"], h) + p[cl.name + "_head.bias"];
        EXPECT_TRUE(
            torch::allclose(out.embeddings[layout.agent_class(i)][ti][bi][k], h, 1e-5, 1e-6));
        EXPECT_TRUE(
            torch::allclose(out.logits[layout.agent_class(i)][ti][bi][k], logits, 1e-5, 1e-6));
      }
      EXPECT_TRUE(torch::allclose(out.hidden[bi][i], h, 1e-5, 1e-6));
    }
  }
}

TEST(ModelsTest, HiddenStateCarriesAcrossCalls) {
  torch::NoGradGuard no_grad;
  const auto spec = Spec("fc_medium");
  model::TeamPolicy policy(*spec, core::ReferenceModelConfig(core::Method::kBcDc, false));
  const torch::Tensor obs = RandomObs(policy.layout(), {4, 3});
  const model::PolicyOutput whole = policy.Forward(obs, policy.InitialHidden(3));
  const model::PolicyOutput first = policy.Forward(obs.narrow(0, 0, 2), policy.InitialHidden(3));
  const model::PolicyOutput second = policy.Forward(obs.narrow(0, 2, 2), first.hidden);
  EXPECT_TRUE(torch::allclose(whole.hidden, second.hidden, 1e-5, 1e-6));
  for (int c = 0; c < 2; ++c) {
    EXPECT_TRUE(torch::allclose(whole.logits[c].narrow(0, 2, 2), second.logits[c], 1e-5, 1e-6));
  }
}

// Gradient of agent 0's logits with respect to agent 1's observation.
double CrossGradient(core::CommKind comm) {
  const auto spec = Spec("pp_easy");
  core::ModelConfig config;
  config.hidden = 16;
  config.comm = comm;
  model::TeamPolicy policy(*spec, config);
  torch::Tensor obs = RandomObs(policy.layout(), {2, 2}).requires_grad_(true);
  policy.Forward(obs, policy.InitialHidden(2)).logits[0].select(2, 0).sum().backward();
  return obs.grad()
      .narrow(-1, policy.layout().obs_offset(1), policy.layout().obs_size(1))
      .abs()
      .sum()
      .item<double>();
}

TEST(ModelsTest, CommunicationIsADifferentiableChannel) {
  EXPECT_EQ(CrossGradient(core::CommKind::kNone), 0.0);
  EXPECT_GT(CrossGradient(core::CommKind::kFullyConnected), 0.0);
  EXPECT_GT(CrossGradient(core::CommKind::kAttention), 0.0);
}

TEST(ModelsTest, SamplingIsSeededAndFollowsTheLogits) {
  torch::NoGradGuard no_grad;
  const auto spec = Spec("pcp_easy");
  core::ModelConfig config;
  config.hidden = 8;
  config.comm_size = core::kCommSize;
  model::TeamPolicy a(*spec, config, 5);
  const torch::Tensor obs = RandomObs(a.layout(), {4096});
  const model::SampledActions s1 = a.Sample(obs, a.InitialHidden(4096));
  a.Seed(5);
  const model::SampledActions s2 = a.Sample(obs, a.InitialHidden(4096));
  EXPECT_TRUE(torch::equal(s1.actions, s2.actions));
  EXPECT_TRUE(torch::equal(s1.messages, s2.messages));
  // Near-uniform initial policies (head shrink): every action and message occurs.
  for (int i = 0; i < a.layout().num_agents(); ++i) {
    const auto counts = torch::bincount(s1.actions.select(1, i));
    EXPECT_EQ(counts.size(0), spec->num_actions(i));
    EXPECT_GT(counts.min().item<int64_t>(), 4096 / spec->num_actions(i) / 2);
  }
  EXPECT_EQ(torch::bincount(s1.messages.flatten()).size(0), core::kCommSize);
}

TEST(ModelsTest, CriticIgnoresOwnActionAndSeesOthers) {
  torch::NoGradGuard no_grad;
  const auto spec = Spec("pcp_medium");
  core::ModelConfig config;
  config.hidden = 16;
  config.permute_within_classes = false;
  model::Critic critic(*spec, config);
  const core::TeamLayout& layout = critic.layout();
  const torch::Tensor obs = RandomObs(layout, {8});
  auto acts = RandomActions(layout, {8});
  const torch::Tensor v = critic.Forward(obs, acts.actions, acts.messages);
  EXPECT_TRUE(torch::equal(v, critic.Forward(obs, acts.actions, acts.messages)));
  acts.actions.select(1, 0).add_(1).remainder_(5);
  const torch::Tensor w = critic.Forward(obs, acts.actions, acts.messages);
  EXPECT_TRUE(torch::equal(v.select(1, 0), w.select(1, 0)));
  EXPECT_FALSE(torch::allclose(v.select(1, 1), w.select(1, 1)));
}

TEST(ModelsTest, CriticPermutesWithinClasses) {
  torch::NoGradGuard no_grad;
  const auto spec = Spec("fc_hard");
  core::ModelConfig config;
  config.hidden = 16;
  model::Critic critic(*spec, config);
  const torch::Tensor obs = RandomObs(critic.layout(), {8});
  const auto acts = RandomActions(critic.layout(), {8});
  EXPECT_FALSE(torch::equal(critic.Forward(obs, acts.actions), critic.Forward(obs, acts.actions)));
}

TEST(ModelsTest, LocalDiscriminatorSeesOnlyItsAgent) {
  torch::NoGradGuard no_grad;
  const auto spec = Spec("fc_medium");
  for (core::DiscriminatorKind kind : {core::DiscriminatorKind::kLocal, core::DiscriminatorKind::kMixed}) {
    core::ModelConfig config;
    config.discriminator = kind;
    config.permute_within_classes = false;
    model::Discriminator disc(*spec, config);
    torch::Tensor obs = RandomObs(disc.layout(), {8});
    const auto acts = RandomActions(disc.layout(), {8});
    const torch::Tensor before = disc.Logits(obs, acts.actions);
    obs.narrow(-1, disc.layout().obs_offset(0), disc.layout().obs_size(0)).add_(1.0);
    const torch::Tensor after = disc.Logits(obs, acts.actions);
    EXPECT_FALSE(torch::allclose(before.select(1, 0), after.select(1, 0)));
    EXPECT_EQ(torch::equal(before.select(1, 4), after.select(1, 4)),
              kind == core::DiscriminatorKind::kLocal);
  }
}

// d(loss)/d(params), zeros for parameters the loss does not reach.
std::vector<torch::Tensor> Gradients(const torch::Tensor& loss,
                                     const std::vector<torch::Tensor>& params) {
  std::vector<torch::Tensor> g = torch::autograd::grad({loss}, params, {}, /*retain_graph=*/false,
                                                       /*create_graph=*/false, /*allow_unused=*/true);
  for (size_t i = 0; i < g.size(); ++i) {
    if (!g[i].defined()) g[i] = torch::zeros_like(params[i]);
  }
  return g;
}

// Q5: with the reference setting the MIM loss also reaches the encoders and GRUs through its
// target z; mim_detach_target removes exactly that path. By the chain rule the attached gradient
// is the detached one plus the gradient of the target path alone (prediction held constant),
// and the target path touches only encoders and GRUs.
TEST(ModelsTest, MimTargetDetachCutsOnlyTheTargetPath) {
  const auto spec = Spec("fc_medium");
  core::ModelConfig config = core::ReferenceModelConfig(core::Method::kMixture, /*easy=*/false);  // attention MIM
  config.hidden = 16;
  ASSERT_FALSE(config.mim_detach_target);  // reference default
  core::ModelConfig detached_config = config;
  detached_config.mim_detach_target = true;
  torch::manual_seed(3);
  model::TeamPolicy attached(*spec, config, 1);
  model::TeamPolicy detached(*spec, detached_config, 1);
  ASSERT_TRUE(model::UnflattenModule(model::FlattenModule(attached), detached).ok());
  const torch::Tensor obs = RandomObs(attached.layout(), {4, 3});

  const model::PolicyOutput out_a = attached.Forward(obs, attached.InitialHidden(3));
  const auto full = Gradients(attached.MimLoss(out_a), attached.parameters());
  const model::PolicyOutput out_d = detached.Forward(obs, detached.InitialHidden(3));
  const auto cut = Gradients(detached.MimLoss(out_d), detached.parameters());
  // The target path alone: lambda * sum_c MSE(const prediction, z_c).
  const model::PolicyOutput out_t = attached.Forward(obs, attached.InitialHidden(3));
  const auto predicted =
      attached.attention_reverse_model()->Predict(out_t.logits, out_t.embeddings);
  torch::Tensor target_loss = torch::zeros({});
  for (size_t c = 0; c < predicted.size(); ++c) {
    target_loss = target_loss +
                  model::MaskedMean((predicted[c].detach() - out_t.embeddings[c]).pow(2).mean(-1), {}).sum();
  }
  const auto target_path = Gradients(target_loss * config.lambda_mim, attached.parameters());

  const auto named = attached.named_parameters();
  ASSERT_EQ(named.size(), full.size());
  int encoder_or_gru = 0;
  for (size_t i = 0; i < full.size(); ++i) {
    const std::string& name = named[i].key();
    const double scale = full[i].abs().max().item<double>() + 1e-12;
    EXPECT_TRUE(torch::allclose(full[i], cut[i] + target_path[i], 1e-4, 1e-5 * scale)) << name;
    const bool recurrent = name.find("_encoder.") != std::string::npos ||
                           name.find("_gru.") != std::string::npos;
    if (recurrent) {
      ++encoder_or_gru;
      // Both settings train the encoder / GRU (through the reverse model's inputs), but only the
      // attached target adds the target-path gradient.
      EXPECT_GT(cut[i].abs().sum().item<double>(), 0.0) << name;
      EXPECT_GT(target_path[i].abs().sum().item<double>(), 1e-3 * full[i].abs().sum().item<double>())
          << name;
      EXPECT_FALSE(torch::allclose(full[i], cut[i], 1e-3, 1e-3 * scale)) << name;
    } else {
      // Heads, communication attention and reverse model: the target path does not reach them.
      EXPECT_EQ(target_path[i].abs().max().item<double>(), 0.0) << name;
      EXPECT_TRUE(torch::allclose(full[i], cut[i], 1e-5, 1e-6 * scale)) << name;
    }
  }
  EXPECT_EQ(encoder_or_gru, 2 * 6);  // 2 classes x (encoder weight and bias, 4 GRU tensors)
}

}  // namespace
}  // namespace mixture::learner
