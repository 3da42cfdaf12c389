// Flat weights: bit-exact round trips, layout hash, and rejection of a different layout.
#include "learner/flat_weights.h"

#include <cstring>

#include "learner/critic.h"
#include "learner/team_policy.h"
#include "learner_test_util.h"

namespace mixture::learner {
namespace {

using test_util::RandomObs;
using test_util::Spec;

TEST(FlatWeightsTest, RoundTripIsBitExact) {
  const auto spec = Spec("fc_hard");
  const ModelConfig config = ReferenceModelConfig(Method::kMixture, false);
  torch::manual_seed(1);
  TeamPolicy a(*spec, config);
  torch::manual_seed(2);
  TeamPolicy b(*spec, config);
  const FlatWeights wa = FlattenModule(a);
  EXPECT_EQ(wa.values.size(), static_cast<size_t>(1813003));
  EXPECT_EQ(wa.layout_hash, FlattenModule(b).layout_hash);
  ASSERT_TRUE(UnflattenModule(wa, b).ok());
  const FlatWeights wb = FlattenModule(b);
  ASSERT_EQ(wa.values.size(), wb.values.size());
  EXPECT_EQ(std::memcmp(wa.values.data(), wb.values.data(), wa.values.size() * sizeof(float)), 0);
  torch::NoGradGuard no_grad;
  const torch::Tensor obs = RandomObs(a.layout(), {2, 3});
  const PolicyOutput oa = a.Forward(obs, a.InitialHidden(3));
  const PolicyOutput ob = b.Forward(obs, b.InitialHidden(3));
  for (size_t c = 0; c < oa.logits.size(); ++c)
    EXPECT_TRUE(torch::equal(oa.logits[c], ob.logits[c]));
  // The hash-only path (what travels over the wire) works too.
  Critic ca(*spec, config), cb(*spec, config);
  const FlatWeights wc = FlattenModule(ca);
  ASSERT_TRUE(UnflattenModule(wc.values.data(), wc.values.size(), wc.layout_hash, cb).ok());
  EXPECT_EQ(FlattenModule(cb).values, wc.values);
}

TEST(FlatWeightsTest, RejectsADifferentLayout) {
  const ModelConfig config = ReferenceModelConfig(Method::kMixture, false);
  TeamPolicy hard(*Spec("fc_hard"), config);
  TeamPolicy medium(*Spec("pcp_medium"), config);
  const FlatWeights w = FlattenModule(hard);
  const FlatWeights before = FlattenModule(medium);
  const Status st = UnflattenModule(w, medium);
  ASSERT_FALSE(st.ok());
  EXPECT_EQ(st.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(st.message().find("tensor 0"), std::string::npos) << st.message();
  EXPECT_NE(st.message().find("perception_encoder.weight"), std::string::npos) << st.message();
  const Status hash_only = UnflattenModule(w.values.data(), w.values.size(), w.layout_hash, medium);
  ASSERT_FALSE(hash_only.ok());
  EXPECT_NE(hash_only.message().find("layout hash"), std::string::npos) << hash_only.message();
  EXPECT_EQ(FlattenModule(medium).values, before.values);  // untouched
  // Same sizes, different names: the hash tells them apart.
  ModelConfig other = config;
  other.hidden = 32;
  TeamPolicy small(*Spec("fc_hard"), other);
  EXPECT_NE(FlattenModule(small).layout_hash, w.layout_hash);
  EXPECT_NE(LayoutHash({{"p:a", {2, 3}}}), LayoutHash({{"p:a", {3, 2}}}));
  EXPECT_NE(LayoutHash({{"p:a", {6}}}), LayoutHash({{"p:b", {6}}}));
}

}  // namespace
}  // namespace mixture::learner
