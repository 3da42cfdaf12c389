// MetricsGate: which Metrics samples `mixture train` believes (docs/security.md, "Metrics").
// Metrics drive a run's end, its summary and the stall watch, so the orchestrator takes a sample
// only from the writer that its own child announced (dds::CreateMetricsWriter writes the
// writer's GUID to RUN/logs/<child>.guid before the first sample), and only for that child's
// source ("actor-3" speaks for "actor/3" alone). Every other sample is refused and counted:
// a foreign participant, a second writer in the run's partition, a child claiming another's
// source. The sources kept are the children's, so nothing a stranger sends grows the
// orchestrator's state. Under DDS Security the GUID is bound to the writer's authenticated
// identity (its participant's GUID prefix is derived from the certificate's subject), so a
// holder of an actor's key cannot pass for the learner.
// Not thread-safe: the orchestrator's follow loop owns it.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <vector>

namespace mixture::run {

class MetricsGate {
 public:
  using Clock = std::chrono::steady_clock;
  // Where child `name`'s Metrics writer GUID is written: DIR/<name>.guid.
  static std::string GuidFile(const std::string& dir, const std::string& name);

  explicit MetricsGate(std::string dir) : dir_(std::move(dir)) {}

  // Child `name` (speaking for `source`) is started or restarted: its old announcement is
  // removed and its old writers are no longer believed.
  void Expect(const std::string& name, const std::string& source);

  // Whether a sample claiming `source` from the writer with publication handle `handle` is
  // taken. `guid_of` gives the writer's GUID (asked once per new writer, and at most once a
  // second for a writer that was refused).
  bool Admit(uint64_t handle, const std::string& source,
             const std::function<std::string(uint64_t)>& guid_of, Clock::time_point now);

  // The publication handles believed for `source`.
  std::vector<uint64_t> Writers(const std::string& source) const;

  int64_t refused() const { return refused_; }
  // The sources of refused samples seen first (at most kMaxRefusedSources kept), for the log.
  const std::map<std::string, int64_t>& refused_sources() const { return refused_sources_; }
  // True once, after the first refusal (the orchestrator logs that one).
  bool first_refusal() { return refused_ > 0 && !logged_ && (logged_ = true); }

  static constexpr size_t kMaxRefusedSources = 16;
  static constexpr size_t kMaxUnknownWriters = 4096;

 private:
  struct Child {
    std::string source, guid;  // guid: "" until announced
  };
  // The child whose announced GUID is `guid` (files are re-read while unannounced), or null.
  const Child* ChildOf(const std::string& guid);
  bool Refuse(const std::string& source);

  std::string dir_;
  std::map<std::string, Child> children_;         // by child name
  std::map<uint64_t, std::string> writers_;       // handle -> the source it may speak for
  std::map<uint64_t, Clock::time_point> unknown_; // refused writers, when last looked up
  std::map<std::string, int64_t> refused_sources_;
  int64_t refused_ = 0;
  bool logged_ = false;
};

}  // namespace mixture::run
