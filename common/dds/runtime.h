// What every distributed role shares: the run it belongs to (DDS domain + partition named
// after the run id), a stop flag set by SIGINT/SIGTERM or a Control STOP sample, and a
// periodic timer for metrics.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <memory>
#include <string>

#include "common/dds/dds.h"
#include "common/dds/writer_pin.h"
#include "common/status.h"

namespace mixture::dds {

struct RunAddress {
  std::string run_id;
  int domain = -1;  // -1: the configured default domain
};

// The largest DDS domain id (the RTPS port mapping of the shipped profiles: 7400 + 250 * domain
// must stay below 65536 with the participant ports above it).
inline constexpr int kMaxDomainId = 232;

// OK for -1 (the profile's default) and 0..kMaxDomainId; else "--domain must be in [-1, 232]".
Status CheckDomain(int domain);

// Checks a run id (letters, digits, '-', '_', '.'; 1-48 characters).
Status ValidateRunId(const std::string& run_id);

// Installs SIGINT/SIGTERM handlers that set the process's stop flag (idempotent).
void InstallStopSignals();
bool StopRequested();
void RequestStop();

// Watches the Control topic: Stopped() once a STOP of this run arrived, a signal, or reading
// the topic failed; error() then holds that failure (sticky: the reader is not polled again),
// and a role returns it once it has stopped, so that the failure is its exit status. Commands
// count only from one writer (WriterPin: the first whose sample arrived, for a child of
// `mixture train` the orchestrator's latched RUN; re-pinned once that writer is gone); the
// others are refused and counted (refused()), as are malformed commands (ValidateControl: no
// Command value, generation <= 0). Not thread-safe (the role's one thread).
class ControlWatcher {
 public:
  // With the environment variable MIXTURE_CONTROL_WRITER (the GUID of the orchestrator's Control
  // writer: `mixture train` gives it to its children) only that writer's commands are taken;
  // without it the first writer that sends one is pinned.
  static StatusOr<std::unique_ptr<ControlWatcher>> Create(const Participant& p);
  bool Stopped();                  // polls the reader
  bool checkpoint_requested();     // a CHECKPOINT since the last call
  // OK, or why the Control topic could not be read ("Control topic: <dds error>").
  const Status& error() const { return error_; }
  // Control samples of other writers than the pinned one, and malformed ones, refused.
  int64_t refused() const { return pin_.refused() + foreign_ + malformed_; }

 private:
  Reader<mixture_msg_Control> reader_;
  WriterPin<mixture_msg_Control> pin_{-1};
  std::string expected_writer_;  // MIXTURE_CONTROL_WRITER ("" = pin the first writer)
  int64_t foreign_ = 0;           // commands of another writer than expected_writer_
  int64_t malformed_ = 0;         // commands ValidateControl refused
  int64_t generation_ = -1;
  bool stop_ = false, checkpoint_ = false;
  Status error_;
};

// The environment variable through which `mixture train` asks a child role for its Metrics
// writer's GUID: the file it names (RUN/logs/<child>.guid) is written, atomically, once the
// writer exists and before its first sample. The orchestrator believes a Metrics sample only
// from the writer its own child announced there, and only for that child's source
// (run/metrics_gate.h, docs/security.md).
inline constexpr char kMetricsGuidFileEnv[] = "MIXTURE_METRICS_GUID_FILE";

// A role's Metrics writer, its GUID written to $MIXTURE_METRICS_GUID_FILE when that is set.
StatusOr<Writer<mixture_msg_Metrics>> CreateMetricsWriter(const Participant& p);

class Every {
 public:
  explicit Every(double seconds) : period_(seconds) {}
  bool Due() {
    const auto now = std::chrono::steady_clock::now();
    if (std::chrono::duration<double>(now - last_).count() < period_) return false;
    last_ = now;
    return true;
  }

 private:
  double period_;
  std::chrono::steady_clock::time_point last_{};
};

}  // namespace mixture::dds
