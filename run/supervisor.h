// The orchestrator's care of its children (run/orchestrator.h): which Metrics it believes
// (run/metrics_gate.h), who is silent or frozen (run/stall_watch.h), and restarts. A child that
// dies by a signal — a crash, the OOM killer, kill -9, or the orchestrator's own SIGKILL of a
// child that stalled — is restarted within the RestartPolicy's bound, with the arguments a
// restart needs: the learner continues from RUN/state (--resume), the replay starts with
// RUN/expert.demo when the learner wrote one. A child that exits with a status said why (bad
// input, a full disk): that, or a spent bound, stops the run.
//
// Limits (S = --silence-seconds, default 10): every child is killed once it has sent nothing for
// S while its DDS participant's lease has expired (SIGSTOP, a frozen host); replay and actors
// (Metrics once a second) also after 3 S whatever DDS says; the learner (Metrics once per
// iteration, and each second while it waits for data) after max(6 S, 3x its longest iteration
// so far); eval (silent while it evaluates, minutes at hard presets) is reported after 12 S and
// never killed for silence alone.
#pragma once

#include <chrono>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "common/status.h"
#include "run/children.h"
#include "run/metrics_gate.h"
#include "run/restart_policy.h"
#include "run/stall_watch.h"

namespace mixture::run {

using Metrics = std::map<std::string, std::map<std::string, double>>;  // source -> values

// The Metrics source of child `name` ("actor-3" -> "actor/3", "replay" -> "replay/0").
std::string SourceOf(const std::string& name);

class Supervisor {
 public:
  using Clock = std::chrono::steady_clock;
  struct Paths {
    std::string dir;   // the run directory (RUN/state, RUN/expert.demo)
    std::string logs;  // RUN/logs: the children's GUID announcements
  };
  Supervisor(Paths paths, int max_restarts, double silence_seconds, ChildProcesses* children);

  // The environment entries child `name` is started with (its GUID announcement file), and the
  // gate and watch told to expect it. Call before Spawn.
  std::map<std::string, std::string> Expect(const std::string& name);
  // Believes a Metrics sample (see MetricsGate::Admit); a believed one is heard by the watch and
  // kept in latest().
  void OnMetrics(uint64_t handle, const std::string& source, std::map<std::string, double> values,
                 const std::function<std::string(uint64_t)>& guid_of);
  // Updates which children's Metrics writers are matched, logs silences and kills the stalled.
  void Watch(const std::function<bool(uint64_t)>& matched);
  // Takes the exits since the last call; returns the cause the run stops with, or "".
  std::string OnExits();
  // Starts every restart whose back-off has passed.
  Status StartDue();

  Metrics& latest() { return latest_; }
  // "restarts 2 (last: replay died (signal 9), restarted (1/5))"; "" before the first.
  std::string Summary() const;
  // The sources silent past their report limit, for the progress line.
  std::string Silent() const { return watch_.Silent(Clock::now()); }
  int64_t refused_metrics() const { return gate_.refused(); }

 private:
  struct Pending {
    std::string name, line;  // line: "replay died (signal 9), restarted (1/5)"
    Clock::time_point at;
  };
  std::vector<std::string> RestartArgs(const std::string& name) const;
  void WatchChild(const std::string& name, Clock::time_point now);
  void FollowLearner(const std::map<std::string, double>& values);

  Paths paths_;
  RestartPolicy policy_;
  double silence_;
  ChildProcesses* children_;
  MetricsGate gate_;
  StallWatch watch_;
  Metrics latest_;
  std::vector<Pending> pending_;
  std::map<std::string, std::string> stalled_;  // child name -> why it was killed
  double longest_iteration_ = 0;
  std::string last_;
};

}  // namespace mixture::run
