#include "run/supervisor.h"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iterator>

#include "common/dds/runtime.h"
#include "common/logging.h"

namespace mixture::run {
namespace {

// " (process 1234 is stopped)" when /proc/PID/stat says so (SIGSTOP, a debugger), else "".
std::string StoppedNote(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
  const std::string stat((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const size_t paren = stat.rfind(')');  // the state follows "(comm) "
  if (pid <= 0 || paren == std::string::npos || paren + 2 >= stat.size()) return "";
  const char state = stat[paren + 2];
  return state == 'T' || state == 't' ? " (process " + std::to_string(pid) + " is stopped)" : "";
}

std::string RoleOf(const std::string& name) { return name.substr(0, name.find('-')); }

}  // namespace

std::string SourceOf(const std::string& name) {
  const size_t dash = name.find('-');
  return dash == std::string::npos ? name + "/0" : name.substr(0, dash) + "/" + name.substr(dash + 1);
}

Supervisor::Supervisor(Paths paths, int max_restarts, double silence_seconds, ChildProcesses* children)
    : paths_(std::move(paths)), policy_(max_restarts), silence_(silence_seconds), children_(children),
      gate_(paths_.logs) {}

void Supervisor::WatchChild(const std::string& name, Clock::time_point now) {
  const std::string role = RoleOf(name);
  StallWatch::Limits limits{silence_, silence_, 3 * silence_};
  if (role == "eval") limits = {12 * silence_, silence_, 0};
  if (role == "learner") {
    const double learner = std::max(6 * silence_, 3 * longest_iteration_);
    limits = {learner, silence_, learner};
  }
  watch_.Watch(SourceOf(name), name, limits, now);
}

std::map<std::string, std::string> Supervisor::Expect(const std::string& name) {
  gate_.Expect(name, SourceOf(name));
  latest_.erase(SourceOf(name));  // only the new process's values from here on
  WatchChild(name, Clock::now());
  return {{dds::kMetricsGuidFileEnv, MetricsGate::GuidFile(paths_.logs, name)}};
}

void Supervisor::FollowLearner(const std::map<std::string, double>& values) {
  const auto it = values.find("iteration_seconds");
  if (it == values.end() || it->second <= longest_iteration_) return;
  longest_iteration_ = it->second;
  const double limit = std::max(6 * silence_, 3 * longest_iteration_);
  watch_.SetLimits("learner/0", limit, limit);
}

void Supervisor::OnMetrics(uint64_t handle, const std::string& source, std::map<std::string, double> values,
                           const std::function<std::string(uint64_t)>& guid_of) {
  const auto now = Clock::now();
  if (!gate_.Admit(handle, source, guid_of, now)) {
    if (gate_.first_refusal()) {
      LOG_WARN("train: refused a Metrics sample for '{}' from a writer that is not that child's own "
               "(counted; docs/security.md \"Metrics\")", source.substr(0, 64));
    }
    return;
  }
  watch_.Heard(source, now);
  if (source == "learner/0") FollowLearner(values);
  latest_[source] = std::move(values);
}

void Supervisor::Watch(const std::function<bool(uint64_t)>& matched) {
  for (const std::string& source : watch_.Sources()) {
    const std::vector<uint64_t> handles = gate_.Writers(source);
    bool any = handles.empty();  // not announced yet: silence alone decides
    for (uint64_t h : handles) any = any || matched(h);
    watch_.SetMatched(source, any);
  }
  for (const StallWatch::Event& e : watch_.Check(Clock::now())) {
    if (!e.silent) {
      LOG_INFO("train: {}", e.line);
      continue;
    }
    LOG_WARN("train: {}{}", e.line, StoppedNote(children_->Pid(e.name)));
    if (e.kill) {
      stalled_[e.name] = e.line;
      children_->Kill(e.name);
    }
  }
}

std::string Supervisor::OnExits() {
  for (const ChildProcesses::Exit& e : children_->TakeExits()) {
    if (e.signal == 0) return e.description;
    const auto now = Clock::now();
    const RestartPolicy::Decision d = policy_.OnDeath(e.name, now);
    const auto stalled = stalled_.find(e.name);
    const std::string died = stalled != stalled_.end() && e.signal == 9
                                 ? e.name + " stalled and was killed (signal 9)"
                                 : e.name + " died (signal " + std::to_string(e.signal) + ")";
    if (stalled != stalled_.end()) stalled_.erase(stalled);
    if (!d.restart) {
      return (died.find("stalled") != std::string::npos ? died + ": " : "") + e.description +
             "; not restarted: " + std::to_string(d.max) + " restarts within " +
             std::to_string(static_cast<int>(RestartPolicy::kWindowSeconds / 60)) + " min already";
    }
    watch_.Unwatch(SourceOf(e.name));
    const std::string count = std::to_string(d.count) + "/" + std::to_string(d.max);
    LOG_WARN("train: {}; restart {} in {:.0f} s ({})", died, count, d.delay_seconds, e.description);
    pending_.push_back({e.name, died + ", restarted (" + count + ")",
                        now + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(d.delay_seconds))});
  }
  return "";
}

std::vector<std::string> Supervisor::RestartArgs(const std::string& name) const {
  std::vector<std::string> args = children_->Args(name);
  std::error_code ec;
  if (name == "learner" && std::find(args.begin(), args.end(), "--resume") == args.end() &&
      (std::filesystem::exists(paths_.dir + "/state", ec) || std::filesystem::exists(paths_.dir + "/state.old", ec))) {
    args.push_back("--resume");  // from its last checkpoint; versions continue from it
  }
  const std::string expert = paths_.dir + "/expert.demo";
  const auto demos = std::find(args.begin(), args.end(), "--demos");
  if (name == "replay" && demos != args.end() && demos + 1 != args.end() && std::filesystem::exists(expert, ec)) {
    *(demos + 1) = expert;  // the learner's whole expert set: table indices stay the learner's
  }
  return args;
}

Status Supervisor::StartDue() {
  const auto now = Clock::now();
  for (auto it = pending_.begin(); it != pending_.end();) {
    if (it->at > now) {
      ++it;
      continue;
    }
    Expect(it->name);  // the same environment: the child keeps the one it was spawned with
    RETURN_IF_ERROR(children_->Restart(it->name, RestartArgs(it->name)));
    LOG_WARN("train: {}", it->line);
    last_ = it->line;
    it = pending_.erase(it);
  }
  return Status::Ok();
}

std::string Supervisor::Summary() const {
  if (policy_.total() == 0) return "";
  return "restarts " + std::to_string(policy_.total()) + " (last: " + last_ + ")";
}

}  // namespace mixture::run
