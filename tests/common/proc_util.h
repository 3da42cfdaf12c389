// Shared by the fault and stall tests: a file's whole text, and the live children of a process
// (read from /proc) with their command lines, to find and signal one role of a `mixture train`.
#pragma once

#include <dirent.h>
#include <sys/types.h>

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

namespace mixture::testing {

inline std::string Slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// /proc/PID/cmdline with its NULs as spaces ("" once the process is gone).
inline std::string CmdLine(pid_t pid) {
  std::string cmdline = Slurp("/proc/" + std::to_string(pid) + "/cmdline");
  for (char& c : cmdline) c = c == '\0' ? ' ' : c;
  return cmdline;
}

// Whether `pid` exists and is no zombie.
inline bool Alive(pid_t pid) {
  const std::string stat = Slurp("/proc/" + std::to_string(pid) + "/stat");
  const size_t paren = stat.rfind(')');
  return paren != std::string::npos && paren + 2 < stat.size() && stat[paren + 2] != 'Z';
}

// Every child of `parent` (a live, not zombie, process), with its command line.
inline std::vector<std::pair<pid_t, std::string>> ChildrenOf(pid_t parent) {
  std::vector<std::pair<pid_t, std::string>> out;
  DIR* proc = opendir("/proc");
  while (dirent* e = proc ? readdir(proc) : nullptr) {
    const pid_t pid = static_cast<pid_t>(std::atoi(e->d_name));
    if (pid <= 0) continue;
    const std::string stat = Slurp("/proc/" + std::to_string(pid) + "/stat");
    const size_t paren = stat.rfind(')');
    if (paren == std::string::npos) continue;
    std::istringstream rest(stat.substr(paren + 2));
    char state;
    pid_t ppid = 0;
    rest >> state >> ppid;
    if (ppid == parent && state != 'Z') out.emplace_back(pid, CmdLine(pid));
  }
  if (proc) closedir(proc);
  return out;
}

// The child of `parent` running `mixture ROLE --run-id ...` (with `also` in its command line);
// -1 if none.
inline pid_t RoleChild(pid_t parent, const std::string& role, const std::string& also = "") {
  for (const auto& [pid, cmd] : ChildrenOf(parent)) {
    if (cmd.find(" " + role + " --run-id ") != std::string::npos && cmd.find(also) != std::string::npos) {
      return pid;
    }
  }
  return -1;
}

// Waits up to `seconds_left` for `text` in a process's log (anything with log_text()); for the
// lines a role prints about itself that no metric carries.
template <typename P>
bool WaitForLog(const P& p, const std::string& text, double seconds_left) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds_left);
  while (p.log_text().find(text) == std::string::npos) {
    if (std::chrono::steady_clock::now() > deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  return true;
}

}  // namespace mixture::testing
