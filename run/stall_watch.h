// StallWatch: which children of a distributed run have stopped sending Metrics. Each watched
// source (a child's Metrics source, e.g. "replay/0") is heard from when one of its samples
// arrives; one silent for longer than its limit is reported once, and once more when it is
// heard from again. The orchestrator only asks while every child process exists, so a silent
// source is a stalled process (stopped, deadlocked, starved), not an exited one. Not
// thread-safe: the orchestrator's follow loop owns it.
#pragma once

#include <chrono>
#include <map>
#include <string>
#include <vector>

namespace mixture::run {

class StallWatch {
 public:
  using Clock = std::chrono::steady_clock;

  // Starts watching `source`, shown as `name`, silent since `now`; reported after
  // `limit_seconds` (> 0) without a sample.
  void Watch(const std::string& source, const std::string& name, double limit_seconds,
             Clock::time_point now);
  // Stops watching `source` (its process exited; Watch again once it is restarted).
  void Unwatch(const std::string& source) { sources_.erase(source); }
  // A sample from `source` arrived at `now` (unwatched sources are ignored).
  void Heard(const std::string& source, Clock::time_point now);
  struct Event {
    std::string name;  // as given to Watch
    std::string line;  // "replay has sent nothing for 10 s", "replay is sending again after 23 s"
    bool silent = false;
  };
  // One event per source that went silent past its limit, or was heard from after that, since
  // the last call.
  std::vector<Event> Check(Clock::time_point now);
  // The names of the sources silent past their limit, for the progress line ("replay 23 s");
  // empty when none is.
  std::string Silent(Clock::time_point now) const;

 private:
  struct Source {
    std::string name;
    double limit = 0;
    Clock::time_point last;
    bool reported = false;   // its silence was reported
    bool recovered = false;  // heard from after that; reported at the next Check
    double silence = 0;      // the reported silence's length, once it ended
  };
  std::map<std::string, Source> sources_;
};

}  // namespace mixture::run
