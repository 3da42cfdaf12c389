#include "envs/heuristics/hungarian.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <limits>
#include <set>
#include <vector>

#include "common/rng.h"

namespace mixture::envs {
namespace {

// Minimum total cost over all injective maps from the smaller side into the larger one.
double BruteForce(const std::vector<double>& cost, int rows, int cols, int row,
                  std::vector<char>* used) {
  const bool rows_small = rows <= cols;
  const int n_small = rows_small ? rows : cols;
  const int n_large = rows_small ? cols : rows;
  if (row == n_small) return 0.0;
  double best = std::numeric_limits<double>::infinity();
  for (int j = 0; j < n_large; ++j) {
    if ((*used)[j]) continue;
    (*used)[j] = 1;
    const double c = rows_small ? cost[row * cols + j] : cost[j * cols + row];
    best = std::min(best, c + BruteForce(cost, rows, cols, row + 1, used));
    (*used)[j] = 0;
  }
  return best;
}

double BruteForce(const std::vector<double>& cost, int rows, int cols) {
  std::vector<char> used(std::max(rows, cols), 0);
  return BruteForce(cost, rows, cols, 0, &used);
}

// Checks that `a` is a valid assignment and returns its cost.
double CheckedCost(const std::vector<double>& cost, int rows, int cols, const std::vector<int>& a) {
  EXPECT_EQ(static_cast<int>(a.size()), rows);
  std::set<int> cols_used;
  double total = 0.0;
  int pairs = 0;
  for (int r = 0; r < rows; ++r) {
    if (a[r] < 0) continue;
    EXPECT_LT(a[r], cols);
    EXPECT_TRUE(cols_used.insert(a[r]).second) << "column " << a[r] << " used twice";
    total += cost[r * cols + a[r]];
    ++pairs;
  }
  EXPECT_EQ(pairs, std::min(rows, cols));
  return total;
}

std::vector<double> RandomCost(Rng& rng, int rows, int cols, bool integer) {
  std::vector<double> cost(rows * cols);
  for (double& c : cost) {
    c = integer ? static_cast<double>(rng.UniformInt(5)) : rng.Uniform(-3.0, 10.0);
  }
  return cost;
}

TEST(HungarianTest, SquareMatchesBruteForce) {
  Rng rng(1);
  for (int iter = 0; iter < 300; ++iter) {
    const int n = 1 + static_cast<int>(rng.UniformInt(6));
    const auto cost = RandomCost(rng, n, n, iter % 2 == 0);
    const auto a = MinCostAssignment(cost, n, n);
    for (int r = 0; r < n; ++r) ASSERT_GE(a[r], 0);
    EXPECT_NEAR(CheckedCost(cost, n, n, a), BruteForce(cost, n, n), 1e-9);
  }
}

TEST(HungarianTest, WideMatchesBruteForce) {
  Rng rng(2);
  for (int iter = 0; iter < 300; ++iter) {
    const int rows = 1 + static_cast<int>(rng.UniformInt(4));
    const int cols = rows + static_cast<int>(rng.UniformInt(4));
    const auto cost = RandomCost(rng, rows, cols, iter % 2 == 0);
    const auto a = MinCostAssignment(cost, rows, cols);
    EXPECT_NEAR(CheckedCost(cost, rows, cols, a), BruteForce(cost, rows, cols), 1e-9);
    const auto b = AssignRectangular(cost, rows, cols);
    EXPECT_NEAR(CheckedCost(cost, rows, cols, b), BruteForce(cost, rows, cols), 1e-9);
  }
}

TEST(HungarianTest, TallLeavesRowsUnassigned) {
  Rng rng(3);
  for (int iter = 0; iter < 300; ++iter) {
    const int cols = 1 + static_cast<int>(rng.UniformInt(4));
    const int rows = cols + 1 + static_cast<int>(rng.UniformInt(3));
    const auto cost = RandomCost(rng, rows, cols, iter % 2 == 0);
    const auto a = AssignRectangular(cost, rows, cols);
    EXPECT_EQ(std::count(a.begin(), a.end(), -1), rows - cols);
    EXPECT_NEAR(CheckedCost(cost, rows, cols, a), BruteForce(cost, rows, cols), 1e-9);
  }
}

TEST(HungarianTest, KnownCase) {
  // Classic 3x3 example: optimum 5 = 1 (0->1) + 2 (1->0) + 2 (2->2).
  const std::vector<double> cost = {4, 1, 3, 2, 0, 5, 3, 2, 2};
  const auto a = MinCostAssignment(cost, 3, 3);
  EXPECT_EQ(a, (std::vector<int>{1, 0, 2}));
}

TEST(HungarianTest, EmptyProblems) {
  EXPECT_TRUE(MinCostAssignment({}, 0, 0).empty());
  EXPECT_TRUE(AssignRectangular({}, 0, 3).empty());
  EXPECT_EQ(AssignRectangular({}, 2, 0), (std::vector<int>{-1, -1}));
}

}  // namespace
}  // namespace mixture::envs
