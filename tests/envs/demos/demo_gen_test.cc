#include "envs/demos/demo_gen.h"

#include <gtest/gtest.h>

#include "envs/demos/demo_io.h"
#include "envs/heuristics/kmeans.h"

namespace mixture::envs {
namespace {

std::shared_ptr<const core::EnvSpec> Spec(const std::string& preset) {
  auto spec = core::MakeEnvSpec(preset);
  EXPECT_TRUE(spec.ok()) << spec.status().ToString();
  return *spec;
}

TEST(GenerateDemosTest, PpEasyWholeEpisodesAndDeterministic) {
  auto spec = Spec("pp_easy");
  std::vector<std::pair<int64_t, int64_t>> reports;
  auto demos = GenerateDemos(spec, 1000, 42, [&](int64_t steps, int64_t episodes) {
    reports.emplace_back(steps, episodes);
  });
  ASSERT_TRUE(demos.ok()) << demos.status().ToString();
  int64_t steps = 0;
  const proto::DemoHeader header =
      MakeDemoHeader(*spec, proto::DEMO_SOURCE_HEURISTIC, "heuristic:pp", 42);
  for (const auto& e : *demos) {
    EXPECT_TRUE(e.won() || e.length() == spec->max_steps) << e.length();
    EXPECT_TRUE(ValidateDemoEpisode(header, e).ok());
    steps += e.length();
  }
  EXPECT_GE(steps, 1000);
  EXPECT_LT(steps - demos->back().length(), 1000);  // stops after the episode reaching 1000
  ASSERT_FALSE(reports.empty());
  EXPECT_EQ(reports.back(), std::make_pair(steps, static_cast<int64_t>(demos->size())));

  auto again = GenerateDemos(spec, 1000, 42);
  ASSERT_TRUE(again.ok());
  ASSERT_EQ(again->size(), demos->size());
  for (size_t k = 0; k < demos->size(); ++k) {
    EXPECT_EQ((*again)[k].SerializeAsString(), (*demos)[k].SerializeAsString());
  }
  auto other = GenerateDemos(spec, 1000, 43);
  ASSERT_TRUE(other.ok());
  EXPECT_NE((*other)[0].SerializeAsString(), (*demos)[0].SerializeAsString());
}

TEST(GenerateDemosTest, EveryDomainWritesAReadableCommFile) {
  for (const char* preset : {"pcp_easy", "fc_easy"}) {
    SCOPED_TRACE(preset);
    auto spec = Spec(preset);
    auto demos = GenerateDemos(spec, 300, 1);
    ASSERT_TRUE(demos.ok()) << demos.status().ToString();
    ASSERT_TRUE(AddHeuristicComm(*spec, &*demos, 2).ok());
    const std::string path = ::testing::TempDir() + "/demo_gen_" + preset + ".demo";
    ASSERT_TRUE(WriteDemoFile(
                    path,
                    MakeDemoHeader(*spec, proto::DEMO_SOURCE_HEURISTIC, "kmeans:26", 1, core::kCommSize),
                    *demos)
                    .ok());
    auto read = ReadDemoFile(path, spec.get());
    ASSERT_TRUE(read.ok()) << read.status().ToString();
    EXPECT_EQ(read->episodes.size(), demos->size());
  }
}

TEST(GenerateDemosTest, RejectsNonPositiveSteps) {
  EXPECT_EQ(GenerateDemos(Spec("pp_easy"), 0, 1).status().code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace mixture::envs
