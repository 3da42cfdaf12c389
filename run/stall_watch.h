// StallWatch: which children of a distributed run have stopped sending Metrics, and which of
// them to kill (the orchestrator then restarts them like crashed ones). Each watched source (a
// child's Metrics source, e.g. "replay/0") is heard from when one of its samples arrives; one
// silent for longer than its limit is reported once, and once more when it is heard from again.
// A silent source is to be killed (once per Watch) when, besides, its Metrics writer is gone
// from DDS (its participant's lease expired: the process is stopped or frozen, not just busy),
// or when its silence reaches its kill limit (a main loop that no longer turns). The
// orchestrator only asks while every child process exists, so a silent source is a stalled
// process (stopped, deadlocked, starved), not an exited one. Not thread-safe: the
// orchestrator's follow loop owns it.
#pragma once

#include <chrono>
#include <map>
#include <string>
#include <vector>

namespace mixture::run {

class StallWatch {
 public:
  using Clock = std::chrono::steady_clock;

  // Seconds of silence: reported after `report` (> 0); killed after `frozen` while its writer
  // is not matched, or after `kill` whatever DDS says (0: never for silence alone).
  struct Limits {
    double report = 10, frozen = 10, kill = 0;
  };
  // Starts watching `source`, shown as `name`, silent since `now`.
  void Watch(const std::string& source, const std::string& name, Limits limits, Clock::time_point now);
  void Watch(const std::string& source, const std::string& name, double report_seconds,
             Clock::time_point now) {
    Watch(source, name, Limits{report_seconds, 0, 0}, now);
  }
  // Changes `source`'s report and kill limits (the learner's follow its longest iteration).
  void SetLimits(const std::string& source, double report, double kill);
  // Whether `source`'s Metrics writer is matched (discovered and alive) now.
  void SetMatched(const std::string& source, bool matched);
  // Stops watching `source` (its process exited; Watch again once it is restarted).
  void Unwatch(const std::string& source) { sources_.erase(source); }
  // The watched sources.
  std::vector<std::string> Sources() const;
  // A sample from `source` arrived at `now` (unwatched sources are ignored).
  void Heard(const std::string& source, Clock::time_point now);
  struct Event {
    std::string name;  // as given to Watch
    std::string line;  // "replay has sent nothing for 10 s", "replay is sending again after 23 s"
    bool silent = false;
    bool kill = false;  // silent past the rules above: kill the process (line says why)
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
    Limits limits;
    Clock::time_point last;
    bool matched = true;
    bool killed = false;     // a kill event was given since Watch
    bool reported = false;   // its silence was reported
    bool recovered = false;  // heard from after that; reported at the next Check
    double silence = 0;      // the reported silence's length, once it ended
  };
  std::map<std::string, Source> sources_;
};

}  // namespace mixture::run
