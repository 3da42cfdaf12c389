// The replay's tables (replay/tables.h) on their own: the expert table's bounds (per live
// source, and in all), which refuse and keep what was there.
#include <gtest/gtest.h>

#include "replay/tables.h"

namespace mixture {
namespace {

proto::DemoEpisode Episode(const std::string& origin, int64_t length) {
  proto::DemoEpisode e;
  e.set_origin(origin);
  e.set_length(length);
  return e;
}

TEST(ExpertTable, ALiveSourceIsBoundedAndOtherSourcesStillGetIn) {
  replay::ExpertTable t;
  using Added = replay::ExpertTable::Added;
  for (int64_t i = 0; i < replay::ExpertTable::kMaxEpisodesPerSource; ++i) {
    ASSERT_EQ(t.Add(Episode("7:" + std::to_string(i), 1)), Added::kYes) << i;
  }
  EXPECT_EQ(t.Add(Episode("7:999999", 1)), Added::kFull);
  EXPECT_FALSE(t.Has("7:999999")) << "a refused episode is not held";
  EXPECT_EQ(t.Add(Episode("7:5", 1)), Added::kDuplicate);
  EXPECT_EQ(t.Add(Episode("8:0", 1)), Added::kYes);
  EXPECT_EQ(t.episodes().size(), static_cast<size_t>(replay::ExpertTable::kMaxEpisodesPerSource + 1));
}

TEST(ExpertTable, TheWholeTableIsBoundedInTeamSteps) {
  replay::ExpertTable t;
  using Added = replay::ExpertTable::Added;
  ASSERT_EQ(t.Add(Episode("", replay::ExpertTable::kMaxSteps - 10)), Added::kYes);
  EXPECT_EQ(t.Add(Episode("", 11)), Added::kFull);
  EXPECT_EQ(t.Add(Episode("1:0", 10)), Added::kYes);
  EXPECT_EQ(t.steps(), replay::ExpertTable::kMaxSteps);
  EXPECT_EQ(t.Add(Episode("1:1", 1)), Added::kFull);
}

}  // namespace
}  // namespace mixture
