// Splitting one line of the project's CSV files (metrics.csv, evals.csv, top --csv): plain
// comma-separated cells, no quoting (no cell the project writes contains a comma).
#pragma once

#include <sstream>
#include <string>
#include <vector>

namespace mixture {

// The cells of `line`; a trailing comma gives a trailing empty cell.
inline std::vector<std::string> SplitCsvLine(const std::string& line) {
  std::vector<std::string> out;
  std::string cell;
  std::istringstream in(line);
  while (std::getline(in, cell, ',')) out.push_back(cell);
  if (!line.empty() && line.back() == ',') out.push_back("");
  return out;
}

}  // namespace mixture
