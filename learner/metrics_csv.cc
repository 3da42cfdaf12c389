#include "learner/metrics_csv.h"

#include <charconv>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <sstream>

#include "common/file_util.h"

namespace mixture::learner {
namespace {

constexpr char kCsvHeader[] =
    "iteration,env_steps,wall_seconds,iteration_seconds,policy_loss,value_loss,bc_loss,mim_loss,"
    "discriminator_loss,expert_prob,policy_prob,mean_reward,rollout_length,rollout_won,"
    "eval_steps_to_win,eval_win_rate,rollout_seconds,reward_seconds,discriminator_seconds,"
    "ppo_seconds";

std::string Fmt(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.6g", v);
  return buf;
}

}  // namespace

const char* MetricsCsvHeader() { return kCsvHeader; }

std::string MetricsCsvText(const std::vector<std::string>& rows) {
  std::string text = std::string(kCsvHeader) + "\n";
  for (const std::string& row : rows) text += row + "\n";
  return text;
}

StatusOr<std::vector<std::string>> MetricsCsvRowsUpTo(const std::string& path, int64_t iteration) {
  std::vector<std::string> rows;
  std::error_code ec;  // exists() without it throws on an unreadable directory
  if (!std::filesystem::exists(path, ec)) return rows;
  ASSIGN_OR_RETURN(std::string csv, ReadFile(path));
  std::istringstream in(csv);
  std::string line;
  std::getline(in, line);  // header
  for (int number = 2; std::getline(in, line); ++number) {
    if (line.empty()) continue;
    const std::string first = line.substr(0, line.find(','));
    int64_t row_iteration = 0;
    const auto [end, ec] = std::from_chars(first.data(), first.data() + first.size(), row_iteration);
    if (ec != std::errc() || end != first.data() + first.size()) {
      return DataLossError(path + ":" + std::to_string(number) + ": iteration '" + first +
                           "' is not a number");
    }
    if (row_iteration <= iteration) rows.push_back(line);
  }
  return rows;
}

StatusOr<MetricsCsvTotals> LastMetricsCsvRow(const std::string& path) {
  ASSIGN_OR_RETURN(std::string csv, ReadFile(path));
  std::istringstream in(csv);
  std::string line, last;
  std::getline(in, line);  // header
  int number = 1, last_number = 0;
  while (std::getline(in, line)) {
    ++number;
    if (!line.empty()) last = line, last_number = number;
  }
  if (last.empty()) return DataLossError(path + ": no iteration row");
  std::istringstream row(last);
  std::string f[3];
  for (auto& field : f) std::getline(row, field, ',');
  MetricsCsvTotals t;
  const auto bad = [&] { return DataLossError(path + ":" + std::to_string(last_number) + ": malformed row"); };
  auto [e1, c1] = std::from_chars(f[0].data(), f[0].data() + f[0].size(), t.iteration);
  auto [e2, c2] = std::from_chars(f[1].data(), f[1].data() + f[1].size(), t.env_steps);
  if (c1 != std::errc() || e1 != f[0].data() + f[0].size() || c2 != std::errc() ||
      e2 != f[1].data() + f[1].size() || f[2].empty()) {
    return bad();
  }
  char* end = nullptr;
  t.wall_seconds = std::strtod(f[2].c_str(), &end);
  if (!end || *end != '\0') return bad();
  return t;
}

std::string MetricsCsvRow(int64_t iteration, int64_t env_steps, double wall,
                          const IterationMetrics& m, bool eval, double score, double win) {
  std::ostringstream row;
  row << iteration << "," << env_steps << "," << Fmt(wall) << "," << Fmt(m.seconds) << ","
      << Fmt(m.policy_loss) << "," << Fmt(m.value_loss) << "," << Fmt(m.bc_loss) << ","
      << Fmt(m.mim_loss) << "," << Fmt(m.discriminator_loss) << "," << Fmt(m.expert_prob) << ","
      << Fmt(m.policy_prob) << "," << Fmt(m.mean_reward) << "," << Fmt(m.rollout_length) << ","
      << Fmt(m.rollout_won) << "," << (eval ? Fmt(score) : "") << "," << (eval ? Fmt(win) : "")
      << "," << Fmt(m.rollout_seconds) << "," << Fmt(m.reward_seconds) << ","
      << Fmt(m.discriminator_seconds) << "," << Fmt(m.ppo_seconds);
  return row.str();
}

}  // namespace mixture::learner
