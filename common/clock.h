// The steady clock and the one elapsed-time helper every role's timing uses.
#pragma once

#include <chrono>

namespace mixture {

using SteadyClock = std::chrono::steady_clock;

// Seconds from `start` to now on the steady clock.
inline double SecondsSince(SteadyClock::time_point start) {
  return std::chrono::duration<double>(SteadyClock::now() - start).count();
}

}  // namespace mixture
