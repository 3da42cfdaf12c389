// The bar charts of `study report` (study/plot.h): a panel with a scale has its axis fixed to it
// and its whiskers clipped to it (issue 32 §1: TLX and SUS on 0-100, no whisker below 0).
#include "study/plot.h"

#include <gtest/gtest.h>

#include <string>

namespace mixture::study {
namespace {

TEST(BarChart, ScaleFixesTheAxisAndClipsWhiskers) {
  BarPanel sus{"SUS", "SUS (0-100)", {"all levels"}, {{"noComm", {90}, {20}}, {"withComm", {10}, {30}}}};
  sus.ymin = 0, sus.ymax = 100;
  BarPanel tasks{"Tasks", "tasks", {"easy"}, {{"noComm", {0.5}, {1.5}}}};
  tasks.ymin = 0;
  BarPanel score{"Score", "score", {"easy"}, {{"noComm", {-3}, {2}}}};  // no scale: below 0 allowed
  const std::string s = BarChartScript({sus, tasks, score}, 900, 300);
  // noComm 90 +- 20 -> [70, 100]; withComm 10 +- 30 -> [0, 40].
  EXPECT_NE(s.find("\"all levels\" 90 70 100 10 0 40\n"), std::string::npos) << s;
  EXPECT_NE(s.find("set yrange [0:100]"), std::string::npos) << s;
  EXPECT_NE(s.find("\"easy\" 0.5 0 2\n"), std::string::npos) << s;
  EXPECT_NE(s.find("set yrange [0:*]"), std::string::npos) << s;
  EXPECT_NE(s.find("\"easy\" -3 -5 -1\n"), std::string::npos) << s;
  EXPECT_NE(s.find("set yrange [*:*]"), std::string::npos) << s;
  EXPECT_NE(s.find("using 2:3:4:xtic(1)"), std::string::npos) << s;
  EXPECT_NE(s.find("using 5:6:7 title"), std::string::npos) << s;
}

}  // namespace
}  // namespace mixture::study
