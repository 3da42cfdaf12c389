#include "envs/heuristics/hungarian.h"

#include <algorithm>
#include <limits>

#include "common/logging.h"

namespace mixture::envs {

// Shortest augmenting paths with row/column potentials (u, v): each row is added in turn and
// joined to the current matching along a path of zero reduced cost, O(rows^2 * cols) overall.
// Arrays are 1-based; column 0 is the virtual start of each augmenting path.
std::vector<int> MinCostAssignment(const std::vector<double>& cost, int rows, int cols) {
  MIXTURE_CHECK(rows <= cols);
  MIXTURE_CHECK(static_cast<int>(cost.size()) == rows * cols);
  constexpr double kInf = std::numeric_limits<double>::infinity();
  std::vector<double> u(rows + 1, 0.0), v(cols + 1, 0.0), min_v(cols + 1);
  std::vector<int> match(cols + 1, 0), way(cols + 1, 0);  // match[j]: row of column j (0 = free)
  std::vector<char> used(cols + 1);
  for (int i = 1; i <= rows; ++i) {
    match[0] = i;
    int j0 = 0;
    std::fill(min_v.begin(), min_v.end(), kInf);
    std::fill(used.begin(), used.end(), 0);
    do {  // Dijkstra-like growth of the alternating tree until a free column is reached.
      used[j0] = 1;
      const int i0 = match[j0];
      const double* row = cost.data() + static_cast<size_t>(i0 - 1) * cols;
      double delta = kInf;
      int j1 = 0;
      for (int j = 1; j <= cols; ++j) {
        if (used[j]) continue;
        const double reduced = row[j - 1] - u[i0] - v[j];
        if (reduced < min_v[j]) {
          min_v[j] = reduced;
          way[j] = j0;
        }
        if (min_v[j] < delta) {
          delta = min_v[j];
          j1 = j;
        }
      }
      for (int j = 0; j <= cols; ++j) {
        if (used[j]) {
          u[match[j]] += delta;
          v[j] -= delta;
        } else {
          min_v[j] -= delta;
        }
      }
      j0 = j1;
    } while (match[j0] != 0);
    do {  // Flip the augmenting path back to the start.
      const int j1 = way[j0];
      match[j0] = match[j1];
      j0 = j1;
    } while (j0 != 0);
  }
  std::vector<int> assignment(rows, -1);
  for (int j = 1; j <= cols; ++j) {
    if (match[j] != 0) assignment[match[j] - 1] = j - 1;
  }
  return assignment;
}

std::vector<int> AssignRectangular(const std::vector<double>& cost, int rows, int cols) {
  if (rows <= cols) return MinCostAssignment(cost, rows, cols);
  std::vector<double> transposed(cost.size());
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) transposed[c * rows + r] = cost[r * cols + c];
  }
  const std::vector<int> col_to_row = MinCostAssignment(transposed, cols, rows);
  std::vector<int> assignment(rows, -1);
  for (int c = 0; c < cols; ++c) assignment[col_to_row[c]] = c;
  return assignment;
}

}  // namespace mixture::envs
