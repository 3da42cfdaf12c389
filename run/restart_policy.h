// RestartPolicy: how often `mixture train` restarts one dead child (a role killed by a signal).
// At most `max_restarts` restarts of the same child within any `window_seconds` (10 min); the
// n-th restart inside the window waits 2^(n-1) s first (1, 2, 4, 8, 16 s for the default 5).
// A child that has run a whole window without dying starts again at 1 s. Not thread-safe: the
// orchestrator's follow loop owns it.
#pragma once

#include <chrono>
#include <deque>
#include <map>
#include <string>

namespace mixture::run {

class RestartPolicy {
 public:
  using Clock = std::chrono::steady_clock;
  static constexpr int kDefaultMaxRestarts = 5;
  static constexpr double kWindowSeconds = 600;

  explicit RestartPolicy(int max_restarts = kDefaultMaxRestarts, double window_seconds = kWindowSeconds)
      : max_(max_restarts), window_(window_seconds) {}

  struct Decision {
    bool restart = false;  // false: the bound is spent, the run stops
    double delay_seconds = 0;
    int count = 0;         // this restart's number within the window (1-based)
    int max = 0;
  };
  // `child` died at `now`: whether to restart it, after how long, and which restart it is.
  // A granted restart is counted at once.
  Decision OnDeath(const std::string& child, Clock::time_point now);
  // Restarts of every child since the start.
  int total() const { return total_; }

 private:
  int max_;
  double window_;
  int total_ = 0;
  std::map<std::string, std::deque<Clock::time_point>> recent_;  // restarts within the window
};

}  // namespace mixture::run
