// study compare: per level and method, the mean and std over runs of the final steps-to-win.
#include "study/compare.h"

#include <filesystem>

#include <gtest/gtest.h>

#include "common/file_util.h"

namespace mixture::study {
namespace {

std::string FakeRun(const std::string& root, const std::string& name, const std::string& method,
                double steps) {
  const std::string dir = root + "/" + name;
  std::filesystem::create_directories(dir);
  EXPECT_TRUE(WriteFileAtomically(dir + "/summary.json",
                                  "{\"method\": \"" + method + "\", \"steps_to_win_mean\": " +
                                      std::to_string(steps) + "}").ok());
  return dir;
}

TEST(StudyCompare, TablesPerLevelAndMethod) {
  const std::string root = (std::filesystem::temp_directory_path() /
                            ("mixture_compare_" + std::to_string(::getpid()))).string();
  std::filesystem::remove_all(root);
  std::vector<CompareRun> runs = {
      {"easy", FakeRun(root, "a", "mixture", 20)}, {"easy", FakeRun(root, "b", "mixture", 24)},
      {"easy", FakeRun(root, "c", "ma_gail", 30)}, {"hard", FakeRun(root, "d", "ma_gail", 70)}};
  ASSERT_TRUE(WriteComparison(runs, root + "/out", /*gnuplot=*/"").ok());
  auto csv = ReadFile(root + "/out/compare.csv");
  ASSERT_TRUE(csv.ok());
  EXPECT_NE(csv->find("easy,mixture,2,22.00,2.83"), std::string::npos) << *csv;  // std of 20, 24
  EXPECT_NE(csv->find("easy,ma_gail,1,30.00,"), std::string::npos) << *csv;
  EXPECT_NE(csv->find("hard,ma_gail,1,70.00,"), std::string::npos) << *csv;
  EXPECT_EQ(csv->find("hard,mixture"), std::string::npos);
  EXPECT_FALSE(ParseCompareRun("easy").ok());
  EXPECT_FALSE(ParseCompareRun("a/b=dir").ok());
  EXPECT_FALSE(WriteComparison({{"easy", root + "/missing"}}, root + "/out2", "").ok());
  if (std::system("command -v gnuplot >/dev/null 2>&1") == 0) {
    ASSERT_TRUE(WriteComparison(runs, root + "/png").ok());
    auto png = ReadFile(root + "/png/compare.png");
    ASSERT_TRUE(png.ok());
    EXPECT_EQ(png->substr(1, 3), "PNG");
  }
}

}  // namespace
}  // namespace mixture::study
