// Flat weights: bit-exact round trips, layout hash, and rejection of a different layout.
#include "model/module_weights.h"
#include "core/flat_weights.h"

#include <cstring>

#include "model/critic.h"
#include "model/team_policy.h"
#include "tests/model/model_test_util.h"

namespace mixture::learner {
namespace {

using test_util::RandomObs;
using test_util::Spec;

TEST(FlatWeightsTest, RoundTripIsBitExact) {
  const auto spec = Spec("fc_hard");
  const core::ModelConfig config = core::ReferenceModelConfig(core::Method::kMixture, false);
  torch::manual_seed(1);
  model::TeamPolicy a(*spec, config);
  torch::manual_seed(2);
  model::TeamPolicy b(*spec, config);
  const core::FlatWeights wa = model::FlattenModule(a);
  EXPECT_EQ(wa.values.size(), static_cast<size_t>(1813003));
  EXPECT_EQ(wa.layout_hash, model::FlattenModule(b).layout_hash);
  ASSERT_TRUE(model::UnflattenModule(wa, b).ok());
  const core::FlatWeights wb = model::FlattenModule(b);
  ASSERT_EQ(wa.values.size(), wb.values.size());
  EXPECT_EQ(std::memcmp(wa.values.data(), wb.values.data(), wa.values.size() * sizeof(float)), 0);
  torch::NoGradGuard no_grad;
  const torch::Tensor obs = RandomObs(a.layout(), {2, 3});
  const model::PolicyOutput oa = a.Forward(obs, a.InitialHidden(3));
  const model::PolicyOutput ob = b.Forward(obs, b.InitialHidden(3));
  for (size_t c = 0; c < oa.logits.size(); ++c)
    EXPECT_TRUE(torch::equal(oa.logits[c], ob.logits[c]));
  // The hash-only path (what travels over the wire) works too.
  model::Critic ca(*spec, config), cb(*spec, config);
  const core::FlatWeights wc = model::FlattenModule(ca);
  ASSERT_TRUE(model::UnflattenModule(wc.values.data(), wc.values.size(), wc.layout_hash, cb).ok());
  EXPECT_EQ(model::FlattenModule(cb).values, wc.values);
}

TEST(FlatWeightsTest, RejectsADifferentLayout) {
  const core::ModelConfig config = core::ReferenceModelConfig(core::Method::kMixture, false);
  model::TeamPolicy hard(*Spec("fc_hard"), config);
  model::TeamPolicy medium(*Spec("pcp_medium"), config);
  const core::FlatWeights w = model::FlattenModule(hard);
  const core::FlatWeights before = model::FlattenModule(medium);
  const Status st = model::UnflattenModule(w, medium);
  ASSERT_FALSE(st.ok());
  EXPECT_EQ(st.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(st.message().find("tensor 0"), std::string::npos) << st.message();
  EXPECT_NE(st.message().find("perception_encoder.weight"), std::string::npos) << st.message();
  const Status hash_only = model::UnflattenModule(w.values.data(), w.values.size(), w.layout_hash, medium);
  ASSERT_FALSE(hash_only.ok());
  EXPECT_NE(hash_only.message().find("layout hash"), std::string::npos) << hash_only.message();
  EXPECT_EQ(model::FlattenModule(medium).values, before.values);  // untouched
  // Same sizes, different names: the hash tells them apart.
  core::ModelConfig other = config;
  other.hidden = 32;
  model::TeamPolicy small(*Spec("fc_hard"), other);
  EXPECT_NE(model::FlattenModule(small).layout_hash, w.layout_hash);
  EXPECT_NE(core::LayoutHash({{"p:a", {2, 3}}}), core::LayoutHash({{"p:a", {3, 2}}}));
  EXPECT_NE(core::LayoutHash({{"p:a", {6}}}), core::LayoutHash({{"p:b", {6}}}));
}

}  // namespace
}  // namespace mixture::learner
