#include "common/dds/runtime.h"

#include <csignal>
#include <cstdlib>
#include <optional>

#include "common/dds/messages.h"
#include "common/file_util.h"
#include "common/logging.h"

namespace mixture::dds {
namespace {
std::atomic<bool> g_stop{false};
extern "C" void OnStopSignal(int) { g_stop.store(true); }
}  // namespace

Status CheckDomain(int domain) {
  if (domain < -1 || domain > kMaxDomainId) {
    return InvalidArgumentError("--domain must be in [-1, " + std::to_string(kMaxDomainId) + "]");
  }
  return Status::Ok();
}

Status ValidateRunId(const std::string& id) {
  if (id.empty() || id.size() > 48) return InvalidArgumentError("--run-id must have 1-48 characters");
  for (char c : id) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == '.')) {
      return InvalidArgumentError("--run-id '" + id + "' may only hold letters, digits, '-', '_', '.'");
    }
  }
  return Status::Ok();
}

void InstallStopSignals() {
  struct sigaction sa {};
  sa.sa_handler = OnStopSignal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}
StatusOr<Writer<mixture_msg_Metrics>> CreateMetricsWriter(const Participant& p) {
  ASSIGN_OR_RETURN(auto writer, Writer<mixture_msg_Metrics>::Create(p));
  const char* file = std::getenv(kMetricsGuidFileEnv);
  if (file && *file) {
    const std::string guid = writer.Guid();
    if (guid.empty()) return InternalError("the Metrics writer has no GUID to give to " + std::string(file));
    Status st = WriteFileAtomically(file, guid + "\n");
    if (!st.ok()) return Status(st.code(), std::string(kMetricsGuidFileEnv) + ": " + st.message());
  }
  return writer;
}

bool StopRequested() { return g_stop.load(); }
void RequestStop() { g_stop.store(true); }

StatusOr<std::unique_ptr<ControlWatcher>> ControlWatcher::Create(const Participant& p) {
  std::unique_ptr<ControlWatcher> w(new ControlWatcher());
  ASSIGN_OR_RETURN(w->reader_, Reader<mixture_msg_Control>::Create(p));
  if (const char* expected = std::getenv("MIXTURE_CONTROL_WRITER")) w->expected_writer_ = expected;
  return w;
}

bool ControlWatcher::Stopped() {
  if (!error_.ok()) return true;
  auto taken = reader_.Take(16, [&](const mixture_msg_Control& c, const SampleInfo& info) {
    if (!info.valid_data) return;
    if (!expected_writer_.empty() && reader_.MatchedWriterGuid(info.publication_handle) != expected_writer_) {
      if (foreign_++ == 0) {
        LOG_WARN("Control: refused a command of another writer than the orchestrator's {} (counted as "
                 "refused_control)", expected_writer_);
      }
      return;
    }
    // Before the pin: a malformed command neither counts nor pins its writer.
    if (Status st = ValidateControl(c); !st.ok()) {
      if (malformed_++ == 0) {
        LOG_WARN("Control: refused a malformed command: {} (counted as refused_control)", st.message());
      }
      return;
    }
    pin_.Offer(info, c.generation, [&] { return c; });
  });
  if (!taken.ok()) {
    error_ = Status(taken.status().code(), "Control topic: " + taken.status().message());
    return true;
  }
  const std::optional<mixture_msg_Control> c = pin_.Resolve(reader_);
  if (pin_.first_refusal()) {
    LOG_WARN("Control: refused a command of another writer than the pinned one (counted as refused_control)");
  }
  if (c && c->generation > generation_) {
    generation_ = c->generation;
    if (c->command == mixture_msg_COMMAND_STOP) stop_ = true;
    if (c->command == mixture_msg_COMMAND_CHECKPOINT) checkpoint_ = true;
  }
  return stop_ || StopRequested();
}

bool ControlWatcher::checkpoint_requested() {
  Stopped();
  const bool c = checkpoint_;
  checkpoint_ = false;
  return c;
}

}  // namespace mixture::dds
