// The child processes of a distributed run, owned by one object: started with fork + execve
// (the `mixture` binary itself, its output appended to LOG_DIR/<name>.log, in its own process
// group so that Ctrl-C reaches only the orchestrator, with PR_SET_PDEATHSIG so that a killed
// orchestrator takes them along), polled without blocking, and stopped and reaped by Stop() or,
// at the latest, by the destructor: no return path leaves a process running.
#pragma once

#include <sys/types.h>

#include <map>
#include <string>
#include <vector>

#include "common/status.h"

namespace mixture::run {

class ChildProcesses {
 public:
  explicit ChildProcesses(std::string log_dir) : log_dir_(std::move(log_dir)) {}
  ~ChildProcesses();  // Stop(5, 2)
  ChildProcesses(const ChildProcesses&) = delete;
  ChildProcesses& operator=(const ChildProcesses&) = delete;

  // Starts `mixture ARGS...` as child `name`; `env` entries replace (or add) variables of this
  // process's environment for that child only (built before fork: nothing allocates after it).
  Status Spawn(const std::string& name, const std::vector<std::string>& args,
               const std::map<std::string, std::string>& env = {});

  // Reaps the children that have exited.
  void Poll();
  // The first child (in start order) that has exited, described with the last line of its log
  // ("learner exited with status 1 (RUN/logs/learner.log: ...)"); empty while all run.
  std::string FirstExit() const;
  // After Stop: the first child that did not exit with status 0, described; empty if none.
  std::string FirstFailure() const;
  bool AllExited() const;
  // The process id of child `name`; -1 when there is none.
  pid_t Pid(const std::string& name) const;

  // Waits up to `grace_seconds` for every child to exit, then SIGTERM, `kill_seconds` later
  // SIGKILL, and reaps every child.
  void Stop(double grace_seconds, double kill_seconds);

 private:
  struct Child {
    std::string name, log;
    pid_t pid = -1;
    bool exited = false;
    int status = 0;
  };
  bool WaitAll(double seconds);
  static std::string Describe(const Child& c);

  std::string log_dir_;
  std::vector<Child> children_;
};

}  // namespace mixture::run
