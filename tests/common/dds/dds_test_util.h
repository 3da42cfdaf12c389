// Shared by the runtime tests: the loopback Cyclone profile, unique run ids, child processes
// of the `mixture` binary with logs, and a Metrics watcher. Tests wait on what the roles
// publish (MetricsWatch::WaitFor blocks on the Metrics reader) or on a child's exit (a pidfd),
// never on sleeps or log text.
#pragma once

#include <poll.h>
#include <signal.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>

#include <chrono>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <functional>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "common/dds/dds.h"
#include "common/dds/messages.h"

namespace mixture::testing {

// Every test process uses the project's loopback profile (never the first real interface).
inline void UseLoopbackProfile() {
  setenv("CYCLONEDDS_URI", "file://" MIXTURE_SOURCE_DIR "/deploy/cyclonedds.xml", 0);
}

inline std::string UniqueRunId(const std::string& name) {
  return name + "-" + std::to_string(getpid()) + "-" +
         std::to_string(std::chrono::steady_clock::now().time_since_epoch().count() % 100000);
}

inline std::string TempDir(const std::string& name) {
  const std::string dir = "/tmp/mixture_test_" + name + "_" + std::to_string(getpid());
  std::string cmd = "rm -rf " + dir + " && mkdir -p " + dir;
  if (std::system(cmd.c_str()) != 0) return "";
  return dir;
}

// A child process running `binary args...` with stdout+stderr into `log`.
class Process {
 public:
  Process() = default;
  Process(const std::string& binary, const std::vector<std::string>& args, const std::string& log) {
    Start(binary, args, log);
  }
  ~Process() { Kill(SIGKILL); }
  Process(const Process&) = delete;
  Process& operator=(const Process&) = delete;
  Process(Process&& o) noexcept : pid_(o.pid_), log_(o.log_) { o.pid_ = -1; }

  void Start(const std::string& binary, const std::vector<std::string>& args, const std::string& log) {
    log_ = log;
    pid_ = fork();
    if (pid_ == 0) {
      std::vector<char*> argv;
      argv.push_back(const_cast<char*>(binary.c_str()));
      for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
      argv.push_back(nullptr);
      FILE* f = std::fopen(log.c_str(), "a");
      if (f) { dup2(fileno(f), 1); dup2(fileno(f), 2); }
      execv(binary.c_str(), argv.data());
      _exit(127);
    }
  }
  void Kill(int sig) {
    if (pid_ > 0) {
      ::kill(pid_, sig);
      int st;
      waitpid(pid_, &st, 0);
      pid_ = -1;
    }
  }
  // Waits up to `seconds` for exit; returns the exit status (128 + signal when killed), or -1
  // if still running. Blocks in poll() on a pidfd (the child's exit wakes it); a kernel
  // without pidfd_open falls back to re-checking every 20 ms.
  int Wait(double seconds) {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    const int fd = pid_ > 0 ? static_cast<int>(syscall(SYS_pidfd_open, pid_, 0)) : -1;
    int status = -1;
    while (pid_ > 0) {
      int st = 0;
      if (waitpid(pid_, &st, WNOHANG) == pid_) {
        pid_ = -1;
        status = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
        break;
      }
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
          deadline - std::chrono::steady_clock::now()).count();
      if (left < 0) break;
      pollfd p{fd, POLLIN, 0};
      const int ms = static_cast<int>(std::min<int64_t>(left, 1 << 30));
      if (fd < 0 || poll(&p, 1, ms) < 0) usleep(20000);
    }
    if (fd >= 0) close(fd);
    return status;
  }
  bool running() const { return pid_ > 0; }
  pid_t pid() const { return pid_; }
  std::string log_text() const {
    std::ifstream in(log_);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  }

 private:
  pid_t pid_ = -1;
  std::string log_;
};

// A valid chunk of `shape` (one 4-step episode) tagged with `version`.
inline core::TrajectoryChunk ValidChunk(const dds::ChunkShape& shape, int64_t version) {
  const int N = shape.num_agents;
  core::TrajectoryChunk c;
  c.length = 4;
  c.policy_version = version;
  c.obs.assign(4 * shape.obs_size, 0.f);
  c.actions.assign(4 * N, 0);
  c.log_probs.assign(4 * N, -1.f);
  c.env_rewards.assign(4 * N, 0.f);
  c.terminals = {0, 0, 0, 1};
  c.segment_starts = {0};
  c.segment_hidden.assign(N * shape.hidden, 0.f);
  c.episode_lengths = {4};
  c.episode_won = {0};
  return c;
}

// Latest metrics per source of one run. WaitFor blocks on the Metrics reader (Reader::Wait, a
// waitset with a read condition) until a sample arrives, then re-evaluates its predicate.
class MetricsWatch {
 public:
  explicit MetricsWatch(const dds::Participant& p)
      : reader_(std::move(*dds::Reader<mixture_msg_Metrics>::Create(p))) {}
  using SampleFn = std::function<void(const std::string& source, const std::map<std::string, double>& values)>;
  // Called by Poll with every sample, in arrival order (tests that need more than the latest).
  void OnSample(SampleFn fn) { on_sample_ = std::move(fn); }
  // Takes every waiting sample; the newest values of each source win.
  void Poll() {
    (void)reader_.Take(256, [&](const mixture_msg_Metrics& m, const dds::SampleInfo& info) {
      if (!info.valid_data) return;
      const std::string source(m.source, strnlen(m.source, sizeof(m.source)));
      latest_[source] = dds::MetricValues(m);
      if (on_sample_) on_sample_(source, latest_[source]);
    });
  }
  double Get(const std::string& source, const std::string& name, double fallback = -1) {
    auto s = latest_.find(source);
    if (s == latest_.end()) return fallback;
    auto v = s->second.find(name);
    return v == s->second.end() ? fallback : v->second;
  }
  // Drops what a source published so far (before a process of the same source restarts).
  void Forget(const std::string& source) {
    Poll();
    latest_.erase(source);
  }
  // Blocks until pred() holds (re-checked after each Metrics sample) or the timeout; returns
  // pred().
  template <typename Pred>
  bool WaitFor(double seconds, Pred pred) {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    Poll();
    while (!pred()) {
      const auto left = std::chrono::duration_cast<std::chrono::nanoseconds>(
          deadline - std::chrono::steady_clock::now()).count();
      bool ready = false;
      if (left <= 0 || !reader_.Wait(left, &ready).ok()) return false;
      Poll();
    }
    return true;
  }

 private:
  dds::Reader<mixture_msg_Metrics> reader_;
  std::map<std::string, std::map<std::string, double>> latest_;
  SampleFn on_sample_;
};

}  // namespace mixture::testing
