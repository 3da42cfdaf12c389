#include "run/metrics_gate.h"

#include <filesystem>

#include "common/file_util.h"

namespace mixture::run {

std::string MetricsGate::GuidFile(const std::string& dir, const std::string& name) {
  return dir + "/" + name + ".guid";
}

void MetricsGate::Expect(const std::string& name, const std::string& source) {
  std::error_code ec;
  std::filesystem::remove(GuidFile(dir_, name), ec);  // the old process's announcement
  children_[name] = Child{source, ""};
  for (auto it = writers_.begin(); it != writers_.end();) {
    it = it->second == source ? writers_.erase(it) : std::next(it);
  }
}

const MetricsGate::Child* MetricsGate::ChildOf(const std::string& guid) {
  if (guid.empty()) return nullptr;
  for (auto& [name, child] : children_) {
    if (child.guid.empty()) {
      auto text = ReadFile(GuidFile(dir_, name));
      if (text.ok()) {
        std::string g = *text;
        while (!g.empty() && (g.back() == '\n' || g.back() == '\r')) g.pop_back();
        child.guid = g;
      }
    }
    if (child.guid == guid) return &child;
  }
  return nullptr;
}

std::vector<uint64_t> MetricsGate::Writers(const std::string& source) const {
  std::vector<uint64_t> out;
  for (const auto& [handle, s] : writers_) {
    if (s == source) out.push_back(handle);
  }
  return out;
}

bool MetricsGate::Refuse(const std::string& source) {
  ++refused_;
  if (refused_sources_.count(source) || refused_sources_.size() < kMaxRefusedSources) ++refused_sources_[source];
  return false;
}

bool MetricsGate::Admit(uint64_t handle, const std::string& source,
                        const std::function<std::string(uint64_t)>& guid_of, Clock::time_point now) {
  if (auto it = writers_.find(handle); it != writers_.end()) {
    return it->second == source ? true : Refuse(source);
  }
  if (auto it = unknown_.find(handle); it != unknown_.end() && now - it->second < std::chrono::seconds(1)) {
    return Refuse(source);
  }
  const Child* child = ChildOf(guid_of(handle));
  if (!child) {
    if (unknown_.size() >= kMaxUnknownWriters) unknown_.clear();
    unknown_[handle] = now;
    return Refuse(source);
  }
  unknown_.erase(handle);
  writers_[handle] = child->source;
  return child->source == source ? true : Refuse(source);
}

}  // namespace mixture::run
