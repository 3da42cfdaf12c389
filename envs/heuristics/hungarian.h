// Minimum-cost assignment (Hungarian algorithm, O(n^2 m)) for the heuristics' matchings.
#pragma once

#include <vector>

namespace mixture::envs {

// `cost` is rows x cols (row-major), rows <= cols. Returns for each row the column assigned
// to it so that the total cost is minimal; every row gets a distinct column.
// For rows > cols, transpose the problem first (see AssignRectangular).
std::vector<int> MinCostAssignment(const std::vector<double>& cost, int rows, int cols);

// Any shape: returns for each row its column, or -1 when the row is left unassigned
// (exactly min(rows, cols) pairs are made).
std::vector<int> AssignRectangular(const std::vector<double>& cost, int rows, int cols);

}  // namespace mixture::envs
