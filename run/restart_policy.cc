#include "run/restart_policy.h"

#include <cmath>

namespace mixture::run {

RestartPolicy::Decision RestartPolicy::OnDeath(const std::string& child, Clock::time_point now) {
  std::deque<Clock::time_point>& recent = recent_[child];
  while (!recent.empty() && std::chrono::duration<double>(now - recent.front()).count() >= window_) {
    recent.pop_front();
  }
  Decision d;
  d.max = max_;
  if (static_cast<int>(recent.size()) >= max_) return d;
  recent.push_back(now);
  ++total_;
  d.restart = true;
  d.count = static_cast<int>(recent.size());
  d.delay_seconds = std::ldexp(1.0, d.count - 1);
  return d;
}

}  // namespace mixture::run
