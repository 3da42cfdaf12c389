#include "run/stall_watch.h"

#include <cmath>

namespace mixture::run {
namespace {

double Seconds(StallWatch::Clock::duration d) { return std::chrono::duration<double>(d).count(); }

std::string WholeSeconds(double s) { return std::to_string(static_cast<long long>(std::floor(s))); }

}  // namespace

void StallWatch::Watch(const std::string& source, const std::string& name, double limit_seconds,
                       Clock::time_point now) {
  Source& s = sources_[source];
  s.name = name;
  s.limit = limit_seconds;
  s.last = now;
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
    if (!s.reported && Seconds(now - s.last) >= s.limit) {
      const std::string silence = WholeSeconds(Seconds(now - s.last));
      events.push_back({s.name, s.name + " has sent nothing for " + silence + " s", true});
      s.reported = true;
    }
  }
  return events;
}

std::string StallWatch::Silent(Clock::time_point now) const {
  std::string out;
  for (const auto& [source, s] : sources_) {
    if (!s.reported) continue;
    out += (out.empty() ? "" : ", ") + s.name + " " + WholeSeconds(Seconds(now - s.last)) + " s";
  }
  return out;
}

}  // namespace mixture::run
