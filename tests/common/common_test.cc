// Status, atomic files, CRC-32 and text-format config loading with errors that name the place.
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>

#include "common/file_util.h"
#include "common/json.h"
#include "common/rng.h"
#include "common/status.h"
#include "common/text_proto.h"
#include "config.pb.h"
#include "study.pb.h"

namespace mixture {
namespace {

std::string TempDir() {
  auto dir = std::filesystem::temp_directory_path() /
             ("mixture_common_test_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  return dir.string();
}

StatusOr<int> ParsePositive(int v) {
  if (v <= 0) return InvalidArgumentError("not positive: " + std::to_string(v));
  return v;
}

Status UsesMacros(int v, int* out) {
  ASSIGN_OR_RETURN(*out, ParsePositive(v));
  RETURN_IF_ERROR(v > 100 ? InvalidArgumentError("too big") : Status::Ok());
  return Status::Ok();
}

TEST(Status, MacrosPropagateErrors) {
  int out = 0;
  EXPECT_TRUE(UsesMacros(5, &out).ok());
  EXPECT_EQ(out, 5);
  Status st = UsesMacros(-1, &out);
  EXPECT_EQ(st.code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(st.ToString(), "INVALID_ARGUMENT: not positive: -1");
  EXPECT_EQ(UsesMacros(500, &out).message(), "too big");
}

TEST(Files, AtomicWriteReplacesWholeFileAndLeavesNoTemp) {
  const std::string path = TempDir() + "/data.bin";
  ASSERT_TRUE(WriteFileAtomically(path, "first").ok());
  ASSERT_TRUE(WriteFileAtomically(path, "second version").ok());
  auto read = ReadFile(path);
  ASSERT_TRUE(read.ok());
  EXPECT_EQ(*read, "second version");
  for (const auto& entry : std::filesystem::directory_iterator(TempDir())) {
    EXPECT_EQ(entry.path().filename().string().find(".tmp."), std::string::npos);
  }
  EXPECT_FALSE(WriteFileAtomically(TempDir() + "/missing/dir/x", "y").ok());
  EXPECT_EQ(ReadFile(TempDir() + "/nope").status().code(), StatusCode::kNotFound);
}

TEST(Files, ABatchedSyncWritesEveryFileWholeAndReportsAFailedSync) {
  const std::string dir = TempDir() + "/batch";
  ASSERT_TRUE(MakeDirs(dir).ok());
  {
    BatchedSync batch(dir);
    for (int i = 0; i < 5; ++i) {
      ASSERT_TRUE(WriteFileAtomically(dir + "/f" + std::to_string(i), std::string(1000 + i, 'a' + i)).ok());
    }
    ASSERT_TRUE(batch.Commit().ok());
  }
  for (int i = 0; i < 5; ++i) {
    auto read = ReadFile(dir + "/f" + std::to_string(i));
    ASSERT_TRUE(read.ok());
    EXPECT_EQ(*read, std::string(1000 + i, 'a' + i));
  }
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    EXPECT_EQ(entry.path().filename().string().find(".tmp."), std::string::npos);
  }
  BatchedSync gone(dir + "/missing");
  const Status st = gone.Commit();
  EXPECT_FALSE(st.ok());
  EXPECT_NE(st.message().find(dir + "/missing"), std::string::npos) << st.message();
  // After the batch, writes sync on their own again (and still replace whole files).
  ASSERT_TRUE(WriteFileAtomically(dir + "/f0", "after").ok());
  EXPECT_EQ(*ReadFile(dir + "/f0"), "after");
}

TEST(Files, Crc32MatchesTheStandardCheckValue) {
  EXPECT_EQ(Crc32("123456789", 9), 0xCBF43926u);
  EXPECT_EQ(Crc32("", 0), 0u);
}

TEST(TextProto, LoadsAValidConfig) {
  const std::string path = TempDir() + "/ok.pbtxt";
  std::ofstream(path) << "env { preset: \"fc_medium\" n_fires: 2 }\nsteps: 500\nwith_comm: true\n";
  proto::DemoGenConfig config;
  ASSERT_TRUE(LoadTextProto(path, &config).ok());
  EXPECT_EQ(config.env().preset(), "fc_medium");
  EXPECT_EQ(config.env().n_fires(), 2);
  EXPECT_EQ(config.steps(), 500);
  EXPECT_TRUE(config.with_comm());
}

TEST(TextProto, ErrorsNameFileLineAndField) {
  const std::string path = TempDir() + "/bad.pbtxt";
  std::ofstream(path) << "steps: 10\nenv { preset: \"pp_easy\" nfires: 3 }\n";
  proto::DemoGenConfig config;
  Status st = LoadTextProto(path, &config);
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.message().find(path + ":2:"), std::string::npos) << st.message();
  EXPECT_NE(st.message().find("nfires"), std::string::npos) << st.message();

  std::ofstream(path) << "steps: \"many\"\n";
  st = LoadTextProto(path, &config);
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.message().find(":1:"), std::string::npos) << st.message();
  EXPECT_NE(st.message().find("steps"), std::string::npos) << st.message();
  EXPECT_EQ(LoadTextProto(TempDir() + "/none.pbtxt", &config).code(), StatusCode::kNotFound);
}

TEST(Rng, DeterministicAndRoughlyUniform) {
  Rng a(7), b(7), c(8);
  EXPECT_EQ(a.NextU64(), b.NextU64());
  EXPECT_NE(a.NextU64(), c.NextU64());
  int counts[5] = {0};
  double sum = 0, sq = 0;
  for (int i = 0; i < 50000; ++i) {
    ++counts[a.UniformInt(5)];
    const double z = a.Normal();
    sum += z;
    sq += z * z;
  }
  for (int k : counts) EXPECT_NEAR(k, 10000, 400);
  EXPECT_NEAR(sum / 50000, 0.0, 0.02);
  EXPECT_NEAR(sq / 50000, 1.0, 0.03);
  EXPECT_NE(Rng::DeriveSeed(1, 0), Rng::DeriveSeed(1, 1));
}

TEST(Json, EscapesAndFormats) {
  JsonObject o;
  o.Add("a", 1).Add("b", "x\"y").Add("c", std::vector<double>{0.5, 2}).Add("d", true);
  EXPECT_EQ(o.ToString(), R"({"a": 1, "b": "x\"y", "c": [0.5, 2.0], "d": true})");
}

TEST(Json, KeysAreEscapedAndUniqueAndNonFiniteIsNull) {
  JsonObject o;
  o.Add("a\"b\n", 1).Add("x", 1.5).Add("x", 2.5).Add("nan", std::nan("")).Add("inf", HUGE_VAL);
  JsonObject inner;
  inner.Add("k", "v\x01");
  o.Add("o", inner);
  EXPECT_EQ(o.ToString(), R"({"a\"b\n": 1, "x": 2.5, "nan": null, "inf": null, "o": {"k": "v\u0001"}})");
}

}  // namespace
}  // namespace mixture

namespace mixture {
namespace {

// Every shipped config parses as the message its name says (train_*, human_*, readme_* and
// fast_* training runs, demos_* demonstration generation, study_* user-study protocols; configs/README.md).
TEST(Configs, ShippedConfigsParse) {
  int checked = 0;
  for (const auto& entry : std::filesystem::directory_iterator(MIXTURE_SOURCE_DIR "/configs")) {
    const std::string name = entry.path().filename().string();
    if (entry.path().extension() != ".pbtxt") continue;
    Status st;
    if (name.rfind("train_", 0) == 0 || name.rfind("human_", 0) == 0 || name.rfind("readme_", 0) == 0 ||
        name.rfind("fast_", 0) == 0) {
      proto::TrainConfig config;
      st = LoadTextProto(entry.path().string(), &config);
      EXPECT_TRUE(config.has_preset()) << name;
    } else if (name.rfind("demos_", 0) == 0) {
      proto::DemoGenConfig config;
      st = LoadTextProto(entry.path().string(), &config);
    } else if (name.rfind("study_", 0) == 0) {
      proto::StudyProtocol protocol;
      st = LoadTextProto(entry.path().string(), &protocol);
      EXPECT_GE(protocol.levels_size(), 1) << name;
    } else {
      ADD_FAILURE() << name << ": config names start with train_, human_, readme_, demos_ or study_";
    }
    EXPECT_TRUE(st.ok()) << st.ToString();
    ++checked;
  }
  EXPECT_GE(checked, 2);
}

}  // namespace
}  // namespace mixture
