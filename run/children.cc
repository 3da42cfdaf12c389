#include "run/children.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <sstream>

#include "common/file_util.h"

extern char** environ;

namespace mixture::run {
namespace {

std::string LastLine(const std::string& path) {
  auto text = ReadFile(path);
  if (!text.ok()) return "";
  std::istringstream in(*text);
  std::string line, last;
  while (std::getline(in, line)) {
    if (!line.empty()) last = line;
  }
  return last;
}

// This process's environment with `overrides` applied, as "KEY=VALUE" strings.
std::vector<std::string> ChildEnvironment(const std::map<std::string, std::string>& overrides) {
  std::vector<std::string> out;
  for (char** e = environ; *e != nullptr; ++e) {
    const std::string entry = *e;
    if (overrides.count(entry.substr(0, entry.find('='))) == 0) out.push_back(entry);
  }
  for (const auto& [key, value] : overrides) out.push_back(key + "=" + value);
  return out;
}

}  // namespace

ChildProcesses::~ChildProcesses() { Stop(5, 2); }

Status ChildProcesses::Spawn(const std::string& name, const std::vector<std::string>& args,
                             const std::map<std::string, std::string>& env) {
  Child c;
  c.name = name;
  c.log = log_dir_ + "/" + name + ".log";
  c.args = args;
  c.env = env;
  RETURN_IF_ERROR(Start(&c));
  children_.push_back(c);
  return Status::Ok();
}

Status ChildProcesses::Restart(const std::string& name, const std::vector<std::string>& args) {
  for (Child& c : children_) {
    if (c.name != name) continue;
    if (!c.exited) return FailedPreconditionError(name + " is still running");
    if (!args.empty()) c.args = args;
    RETURN_IF_ERROR(Start(&c));
    c.exited = c.taken = false;
    c.status = 0;
    return Status::Ok();
  }
  return NotFoundError("no child named " + name);
}

Status ChildProcesses::Start(Child* c) {
  std::error_code ec;
  static const std::string self = std::filesystem::read_symlink("/proc/self/exe", ec).string();
  if (self.empty()) return InternalError("cannot start " + c->name + ": /proc/self/exe unreadable (" + ec.message() + ")");
  std::vector<std::string> strings = {self};
  strings.insert(strings.end(), c->args.begin(), c->args.end());
  std::vector<char*> argv;
  for (std::string& s : strings) argv.push_back(s.data());
  argv.push_back(nullptr);
  std::vector<std::string> env_strings = ChildEnvironment(c->env);
  std::vector<char*> envp;
  for (std::string& s : env_strings) envp.push_back(s.data());
  envp.push_back(nullptr);
  const char* log = c->log.c_str();
  const pid_t parent = getpid();
  const pid_t pid = fork();
  if (pid < 0) return InternalError("fork failed for " + c->name);
  if (pid == 0) {  // only async-signal-safe calls from here on
    prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (getppid() != parent) _exit(1);
    const int fd = open(log, O_WRONLY | O_CREAT | O_APPEND, 0644);
    if (fd >= 0) {
      dup2(fd, 1);
      dup2(fd, 2);
      close(fd);
    }
    setpgid(0, 0);
    execve(argv[0], argv.data(), envp.data());
    _exit(127);
  }
  c->pid = pid;
  return Status::Ok();
}

void ChildProcesses::Poll() {
  for (Child& c : children_) {
    int status = 0;
    if (!c.exited && waitpid(c.pid, &status, WNOHANG) == c.pid) {
      c.exited = true;
      c.status = status;
    }
  }
}

std::vector<ChildProcesses::Exit> ChildProcesses::TakeExits() {
  std::vector<Exit> out;
  for (Child& c : children_) {
    if (!c.exited || c.taken) continue;
    c.taken = true;
    out.push_back({c.name, Describe(c), WIFSIGNALED(c.status) ? WTERMSIG(c.status) : 0});
  }
  return out;
}

std::string ChildProcesses::Describe(const Child& c) {
  const std::string how = WIFSIGNALED(c.status)
                              ? " was killed by signal " + std::to_string(WTERMSIG(c.status))
                              : " exited with status " + std::to_string(WEXITSTATUS(c.status));
  return c.name + how + " (" + c.log + ": " + LastLine(c.log) + ")";
}

std::vector<std::string> ChildProcesses::Args(const std::string& name) const {
  for (const Child& c : children_) {
    if (c.name == name) return c.args;
  }
  return {};
}

pid_t ChildProcesses::Pid(const std::string& name) const {
  for (const Child& c : children_) {
    if (c.name == name) return c.pid;
  }
  return -1;
}

void ChildProcesses::Kill(const std::string& name) {
  for (const Child& c : children_) {
    if (c.name == name && !c.exited && c.pid > 0) kill(c.pid, SIGKILL);
  }
}

std::string ChildProcesses::FirstExit() const {
  for (const Child& c : children_) {
    if (c.exited) return Describe(c);
  }
  return "";
}

std::string ChildProcesses::FirstFailure() const {
  for (const Child& c : children_) {
    if (c.exited && !c.taken && (!WIFEXITED(c.status) || WEXITSTATUS(c.status) != 0)) return Describe(c);
  }
  return "";
}

bool ChildProcesses::AllExited() const {
  for (const Child& c : children_) {
    if (!c.exited) return false;
  }
  return true;
}

bool ChildProcesses::WaitAll(double seconds) {
  const auto start = std::chrono::steady_clock::now();
  while (true) {
    Poll();
    if (AllExited()) return true;
    if (std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() >= seconds) {
      return false;
    }
    usleep(50000);
  }
}

void ChildProcesses::Stop(double grace_seconds, double kill_seconds) {
  if (WaitAll(grace_seconds)) return;
  for (const Child& c : children_) {
    if (!c.exited) kill(c.pid, SIGTERM);
  }
  if (WaitAll(kill_seconds)) return;
  for (const Child& c : children_) {
    if (!c.exited) kill(c.pid, SIGKILL);
  }
  WaitAll(5);
}

}  // namespace mixture::run
