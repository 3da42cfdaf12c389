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

  // Starts the exited child `name` again, with `args` (those it was started with when empty)
  // and its environment; its log is appended to and Pid() names the new process.
  Status Restart(const std::string& name, const std::vector<std::string>& args = {});

  // Reaps the children that have exited.
  void Poll();
  struct Exit {
    std::string name, description;  // description as FirstExit's
    int signal = 0;                  // the signal that killed it; 0 when it exited
  };
  // The children that exited since the last call (each exit once), in start order.
  std::vector<Exit> TakeExits();
  // The first child (in start order) that has exited, described with the last line of its log
  // ("learner exited with status 1 (RUN/logs/learner.log: ...)"); empty while all run.
  std::string FirstExit() const;
  // After Stop: the first child that did not exit with status 0, described, among those whose
  // exit TakeExits has not returned (those were handled); empty if none.
  std::string FirstFailure() const;
  bool AllExited() const;
  // The arguments child `name` was (last) started with; empty when there is none.
  std::vector<std::string> Args(const std::string& name) const;
  // SIGKILL to child `name` if it runs (a stalled one: Poll then reaps it as killed by signal 9).
  void Kill(const std::string& name);
  // The process id of child `name`; -1 when there is none.
  pid_t Pid(const std::string& name) const;

  // Waits up to `grace_seconds` for every child to exit, then SIGTERM, `kill_seconds` later
  // SIGKILL, and reaps every child.
  void Stop(double grace_seconds, double kill_seconds);

 private:
  struct Child {
    std::string name, log;
    std::vector<std::string> args;
    std::map<std::string, std::string> env;
    pid_t pid = -1;
    bool exited = false, taken = false;  // taken: returned by TakeExits
    int status = 0;
  };
  // Forks and execs `c` (sets c->pid).
  static Status Start(Child* c);
  bool WaitAll(double seconds);
  static std::string Describe(const Child& c);

  std::string log_dir_;
  std::vector<Child> children_;
};

}  // namespace mixture::run
