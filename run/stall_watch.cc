#include "run/stall_watch.h"

#include <cmath>

namespace mixture::run {
namespace {

double Seconds(StallWatch::Clock::duration d) { return std::chrono::duration<double>(d).count(); }

std::string WholeSeconds(double s) { return std::to_string(static_cast<long long>(std::floor(s))); }

}  // namespace

void StallWatch::Watch(const std::string& source, const std::string& name, Limits limits,
                       Clock::time_point now) {
  Source& s = sources_[source];
  s = Source{};
  s.name = name;
  s.limits = limits;
  s.last = now;
}

void StallWatch::SetLimits(const std::string& source, double report, double kill) {
  if (auto it = sources_.find(source); it != sources_.end()) {
    it->second.limits.report = report;
    it->second.limits.kill = kill;
  }
}

void StallWatch::SetMatched(const std::string& source, bool matched) {
  if (auto it = sources_.find(source); it != sources_.end()) it->second.matched = matched;
}

std::vector<std::string> StallWatch::Sources() const {
  std::vector<std::string> out;
  for (const auto& [source, s] : sources_) out.push_back(source);
  return out;
}

void StallWatch::Heard(const std::string& source, Clock::time_point now) {
  const auto it = sources_.find(source);
  if (it == sources_.end()) return;
  Source& s = it->second;
  if (s.reported) {
    s.reported = false;
    s.recovered = true;
    s.silence = Seconds(now - s.last);
  }
  s.last = now;
}

std::vector<StallWatch::Event> StallWatch::Check(Clock::time_point now) {
  std::vector<Event> events;
  for (auto& [source, s] : sources_) {
    if (s.recovered) {
      events.push_back({s.name, s.name + " is sending again after " + WholeSeconds(s.silence) + " s", false});
      s.recovered = false;
    }
    const double quiet = Seconds(now - s.last);
    if (!s.reported && quiet >= s.limits.report) {
      events.push_back({s.name, s.name + " has sent nothing for " + WholeSeconds(quiet) + " s", true});
      s.reported = true;
    }
    if (!s.killed) {
      std::string why;
      if (!s.matched && s.limits.frozen > 0 && quiet >= s.limits.frozen) {
        why = "its DDS participant's lease expired";
      }
      if (why.empty() && s.limits.kill > 0 && quiet >= s.limits.kill) {
        why = "its limit is " + WholeSeconds(s.limits.kill) + " s";
      }
      if (!why.empty()) {
        events.push_back({s.name, s.name + " has sent nothing for " + WholeSeconds(quiet) + " s (" + why +
                                      "): killed, to be restarted",
                          true, true});
        s.killed = true;
      }
    }
  }
  return events;
}

std::string StallWatch::Silent(Clock::time_point now) const {
  std::string out;
  for (const auto& [source, s] : sources_) {
    if (!s.reported) continue;  // killed ones stay listed until Unwatch
    out += (out.empty() ? "" : ", ") + s.name + " " + WholeSeconds(Seconds(now - s.last)) + " s";
  }
  return out;
}

}  // namespace mixture::run
