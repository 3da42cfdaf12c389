// The policy-architecture fields of TrainConfig (comm, comm_heads, comm_layer_norm,
// reverse_model, reverse_heads; docs/config.md): unset they give the method's reference
// model on every preset; set they build what they name; what a manifest records (ToProto)
// resolves to the same architecture, with or without the new fields (older runs); and every
// combination the reference's agent classes do not define is refused with one line that
// starts with the field at fault.
#include <google/protobuf/text_format.h>
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "config.pb.h"
#include "core/env_spec.h"
#include "core/trainer_config.h"

namespace mixture::core {
namespace {

proto::TrainConfig Parse(const std::string& text) {
  proto::TrainConfig p;
  EXPECT_TRUE(google::protobuf::TextFormat::ParseFromString(text, &p)) << text;
  return p;
}

// Resolve + validate, as `mixture train --config` does.
StatusOr<TrainerConfig> Load(const std::string& text) {
  auto c = ResolveTrainerConfig(Parse(text), "", "");
  if (!c.ok()) return c.status();
  RETURN_IF_ERROR(ValidateTrainerConfig(*c));
  return c;
}

void ExpectSameModel(const ModelConfig& a, const ModelConfig& b, const std::string& what) {
  EXPECT_EQ(a.comm, b.comm) << what;
  EXPECT_EQ(a.mim, b.mim) << what;
  EXPECT_EQ(a.hidden, b.hidden) << what;
  EXPECT_EQ(a.comm_heads, b.comm_heads) << what;
  EXPECT_EQ(a.comm_layer_norm, b.comm_layer_norm) << what;
  EXPECT_EQ(a.reverse_heads, b.reverse_heads) << what;
  EXPECT_EQ(a.lambda_mim, b.lambda_mim) << what;
  EXPECT_EQ(a.comm_size, b.comm_size) << what;
  EXPECT_EQ(a.discriminator, b.discriminator) << what;
}

TEST(ArchitectureFields, UnsetFieldsGiveTheMethodsReferenceModel) {
  for (const std::string& preset : PresetNames()) {
    for (const char* method : {"mixture", "ma_gail", "nc_ma_gail", "bc_dc", "marl"}) {
      const std::string what = preset + " " + method;
      auto c = Load("preset: '" + preset + "' method: '" + method + "'");
      ASSERT_TRUE(c.ok()) << what << ": " << c.status().ToString();
      ExpectSameModel(c->model, ReferenceModelConfig(*ParseMethod(method), DifficultyOf(preset) == Difficulty::kEasy),
                      what);
      EXPECT_EQ(c->model.comm_heads, 2) << what;
      EXPECT_TRUE(c->model.comm_layer_norm) << what;
      EXPECT_EQ(c->model.reverse_heads, 2) << what;
    }
  }
}

TEST(ArchitectureFields, SetFieldsBuildWhatTheyName) {
  auto c = Load("preset: 'pp_easy' method: 'mixture' comm: 'attention' comm_heads: 4 comm_layer_norm: false "
                "reverse_model: 'attention' reverse_heads: 1 hidden: 32");
  ASSERT_TRUE(c.ok()) << c.status().ToString();
  EXPECT_EQ(c->model.comm, CommKind::kAttention);
  EXPECT_EQ(c->model.comm_heads, 4);
  EXPECT_FALSE(c->model.comm_layer_norm);
  EXPECT_EQ(c->model.mim, MimKind::kAttention);
  EXPECT_EQ(c->model.reverse_heads, 1);
  EXPECT_EQ(c->model.hidden, 32);
  EXPECT_DOUBLE_EQ(c->model.lambda_mim, 0.1);  // the method's (easy MixTURE)
  // MLPAttentionMIMAgents: attention communication with the MLP reverse model.
  c = Load("preset: 'pp_medium' method: 'mixture' reverse_model: 'mlp'");
  ASSERT_TRUE(c.ok()) << c.status().ToString();
  EXPECT_EQ(c->model.comm, CommKind::kAttention);
  EXPECT_EQ(c->model.mim, MimKind::kMlp);
  EXPECT_DOUBLE_EQ(c->model.lambda_mim, 0.01);
}

TEST(ArchitectureFields, LambdaMimFollowsTheReverseModel) {
  // No reverse model: no MIM weight unless set.
  auto c = Load("preset: 'pp_easy' method: 'mixture' comm: 'attention' reverse_model: 'none'");
  ASSERT_TRUE(c.ok()) << c.status().ToString();
  EXPECT_EQ(c->model.lambda_mim, 0.0);
  // A method without a MIM model given one: MixTURE's weight of the difficulty.
  c = Load("preset: 'pcp_easy' method: 'nc_ma_gail' comm: 'fully_connected' reverse_model: 'mlp'");
  ASSERT_TRUE(c.ok()) << c.status().ToString();
  EXPECT_DOUBLE_EQ(c->model.lambda_mim, 0.1);
  c = Load("preset: 'fc_medium' method: 'marl' comm: 'attention' reverse_model: 'attention'");
  ASSERT_TRUE(c.ok()) << c.status().ToString();
  EXPECT_DOUBLE_EQ(c->model.lambda_mim, 0.01);
  // Set explicitly, it wins.
  c = Load("preset: 'fc_medium' method: 'marl' comm: 'attention' reverse_model: 'attention' lambda_mim: 0.5");
  ASSERT_TRUE(c.ok()) << c.status().ToString();
  EXPECT_DOUBLE_EQ(c->model.lambda_mim, 0.5);
}

TEST(ArchitectureFields, TheRecordedConfigRebuildsTheSameArchitecture) {
  const std::vector<std::string> configs = {
      "preset: 'pp_easy' method: 'mixture'",
      "preset: 'pp_medium' method: 'mixture'",
      "preset: 'fc_easy' method: 'mixture' comm: 'attention' comm_heads: 4 comm_layer_norm: false "
      "reverse_model: 'attention' reverse_heads: 1",
      "preset: 'pcp_easy' method: 'bc_dc' comm_heads: 1",
      "preset: 'pp_easy' method: 'ma_gail' comm: 'fully_connected'",
  };
  for (const std::string& text : configs) {
    auto c = Load(text);
    ASSERT_TRUE(c.ok()) << text << ": " << c.status().ToString();
    proto::TrainConfig recorded;
    ToProto(*c, &recorded);
    auto again = CheckpointTrainerConfig(recorded, "manifest.pbtxt");
    ASSERT_TRUE(again.ok()) << text << ": " << again.status().ToString();
    ExpectSameModel(again->model, c->model, text);
    // A manifest written before these fields existed: the method's defaults, as then.
    if (text.find("comm") == std::string::npos && text.find("reverse") == std::string::npos) {
      recorded.clear_comm();
      recorded.clear_reverse_model();
      recorded.clear_comm_heads();
      recorded.clear_comm_layer_norm();
      recorded.clear_reverse_heads();
      again = CheckpointTrainerConfig(recorded, "manifest.pbtxt");
      ASSERT_TRUE(again.ok()) << text << ": " << again.status().ToString();
      ExpectSameModel(again->model, c->model, text + " (old manifest)");
    }
  }
}

TEST(ArchitectureFields, BadCombinationsAreRefusedNamingTheFields) {
  struct Bad {
    std::string text;
    std::string starts;  // the error's first words
  };
  const std::vector<Bad> bad = {
      {"preset: 'pp_easy' method: 'mixture' comm: 'attention' comm_heads: 3", "comm_heads 3 must divide hidden 64"},
      {"preset: 'pp_easy' method: 'mixture' comm: 'attention' comm_heads: 0", "comm_heads 0 must divide hidden 64"},
      {"preset: 'pp_easy' method: 'mixture' comm: 'attention' comm_heads: 128", "comm_heads 128 must divide hidden"},
      {"preset: 'pp_medium' method: 'mixture' hidden: 30 comm_heads: 4", "comm_heads 4 must divide hidden 30"},
      {"preset: 'pp_medium' method: 'mixture' reverse_heads: 3", "reverse_heads 3 must divide hidden 256"},
      {"preset: 'pp_easy' method: 'mixture' comm: 'none'", "reverse_model 'mlp' needs comm 'fully_connected' or"},
      {"preset: 'pp_easy' method: 'marl' reverse_model: 'mlp'", "reverse_model 'mlp' needs comm"},
      {"preset: 'pp_easy' method: 'mixture' reverse_model: 'attention'", "reverse_model 'attention' needs comm 'attention'"},
      {"preset: 'pp_medium' method: 'mixture' comm: 'fully_connected'", "reverse_model 'attention' needs comm 'attention'"},
      {"preset: 'pp_easy' method: 'mixture' reverse_model: 'none' lambda_mim: 0.1", "lambda_mim 0.1 needs a reverse_model"},
      {"preset: 'pp_easy' method: 'mixture' lambda_mim: 0", "reverse_model 'mlp' needs lambda_mim > 0"},
      {"preset: 'pp_easy' method: 'mixture' comm_heads: 2", "comm_heads is for comm 'attention' only"},
      {"preset: 'pp_easy' method: 'marl' comm_layer_norm: false", "comm_layer_norm is for comm 'attention' only"},
      {"preset: 'pp_easy' method: 'mixture' comm: 'attention' reverse_heads: 2", "reverse_heads is for reverse_model"},
      {"preset: 'pp_easy' method: 'mixture' comm: 'gossip'", "comm: unknown value 'gossip'"},
      {"preset: 'pp_easy' method: 'mixture' reverse_model: 'cnn'", "reverse_model: unknown value 'cnn'"},
      {"preset: 'pp_easy' method: 'bc_dc' reverse_model: 'attention'", "reverse_model 'attention' needs PPO"},
  };
  for (const Bad& b : bad) {
    auto c = Load(b.text);
    ASSERT_FALSE(c.ok()) << b.text;
    const std::string& message = c.status().message();
    EXPECT_EQ(message.rfind(b.starts, 0), 0u) << b.text << " -> " << message;
    EXPECT_EQ(message.find('\n'), std::string::npos) << "one line: " << message;
  }
}

}  // namespace
}  // namespace mixture::core
