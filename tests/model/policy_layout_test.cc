// core::PolicyTensors (arithmetic, no LibTorch) against the real module's layout: the replay and
// the actors size and check weights with it, so it must be exactly what FlattenModule sends.
#include "core/policy_layout.h"
#include "core/trainer_config.h"

#include <gtest/gtest.h>

#include <string>

#include "model/module_weights.h"
#include "model/team_policy.h"

namespace mixture::model {
namespace {

void ExpectSameLayout(const std::string& preset, const core::ModelConfig& config) {
  auto spec = core::MakeEnvSpec(preset);
  ASSERT_TRUE(spec.ok()) << spec.status().ToString();
  TeamPolicy policy(**spec, config);
  const std::vector<core::TensorLayout> module = ModuleLayout(policy);
  const std::vector<core::TensorLayout> computed = core::PolicyTensors(**spec, config);
  const std::string what = preset + " comm " + core::CommKindName(config.comm) + " mim " +
                           core::MimKindName(config.mim) + " comm_size " +
                           std::to_string(config.comm_size);
  ASSERT_EQ(computed.size(), module.size()) << what;
  for (size_t k = 0; k < module.size(); ++k) {
    EXPECT_EQ(computed[k].name, module[k].name) << what << " tensor " << k;
    EXPECT_EQ(computed[k].shape, module[k].shape) << what << " " << module[k].name;
  }
  const core::PolicyLayoutInfo info = core::PolicyLayout(**spec, config);
  const core::FlatWeights flat = FlattenModule(policy);
  EXPECT_EQ(info.layout_hash, flat.layout_hash) << what;
  EXPECT_EQ(info.num_values, static_cast<int64_t>(flat.values.size())) << what;
}

TEST(PolicyLayout, EveryMethodPresetAndModelVariantMatchesTheModule) {
  for (const std::string& preset : core::PresetNames()) {
    const bool easy = core::DifficultyOf(preset) == core::Difficulty::kEasy;
    for (core::Method m : {core::Method::kMarl, core::Method::kBcDc, core::Method::kNcMaGail,
                           core::Method::kMaGail, core::Method::kMixture}) {
      ExpectSameLayout(preset, core::ReferenceModelConfig(m, easy));
    }
  }
  for (core::CommKind comm : {core::CommKind::kNone, core::CommKind::kFullyConnected,
                              core::CommKind::kAttention}) {
    for (core::MimKind mim : {core::MimKind::kNone, core::MimKind::kMlp, core::MimKind::kAttention}) {
      for (int comm_size : {0, core::kCommSize}) {
        core::ModelConfig config;
        config.comm = comm;
        config.mim = mim;
        config.hidden = 16;
        config.lambda_mim = mim == core::MimKind::kNone ? 0.0 : 0.1;
        config.comm_size = comm_size;
        for (const char* preset : {"pp_easy", "pcp_medium", "fc_easy"}) ExpectSameLayout(preset, config);
      }
    }
  }
  // Architecture by config: no LayerNorm (its two tensors leave the layout), 1 or 4 heads.
  for (bool layer_norm : {true, false}) {
    for (int heads : {1, 4}) {
      core::ModelConfig config;
      config.comm = core::CommKind::kAttention;
      config.mim = core::MimKind::kAttention;
      config.hidden = 16;
      config.lambda_mim = 0.01;
      config.comm_heads = config.reverse_heads = heads;
      config.comm_layer_norm = layer_norm;
      for (const char* preset : {"pp_easy", "fc_medium"}) ExpectSameLayout(preset, config);
      core::ModelConfig other = config;
      other.comm_layer_norm = !layer_norm;
      const auto spec = *core::MakeEnvSpec("pp_easy");
      EXPECT_EQ(core::PolicyTensors(*spec, config).size() + (layer_norm ? 0 : 2),
                core::PolicyTensors(*spec, other).size() + (layer_norm ? 2 : 0));
    }
  }
}

}  // namespace
}  // namespace mixture::model
