#include "common/dds/dds.h"

#include <chrono>

#include "common/dds/profile.h"

namespace mixture::dds {
namespace {

struct QosDeleter {
  void operator()(dds_qos_t* q) const { dds_delete_qos(q); }
};
using QosPtr = std::unique_ptr<dds_qos_t, QosDeleter>;

// Reliable and transient-local: a late joiner gets the last `depth` samples (0 = all).
void SetReliableLatched(dds_qos_t* qos, int32_t depth) {
  const dds_history_kind_t kind = depth > 0 ? DDS_HISTORY_KEEP_LAST : DDS_HISTORY_KEEP_ALL;
  dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, DDS_SECS(10));
  dds_qset_history(qos, kind, depth);
  dds_qset_durability(qos, DDS_DURABILITY_TRANSIENT_LOCAL);
  dds_qset_durability_service(qos, 0, kind, depth, DDS_LENGTH_UNLIMITED, DDS_LENGTH_UNLIMITED,
                              DDS_LENGTH_UNLIMITED);
}

// The QoS of every topic (design §3, docs/protocol.md). Readers and writers of a topic use
// the same profile, so they always match.
QosPtr TopicQos(Topic topic) {
  QosPtr q(dds_create_qos());
  dds_qos_t* qos = q.get();
  switch (topic) {
    case Topic::kTrajectory:
      // Reliable keep-all, never best-effort for trajectories. The replay always drains its
      // reader (a full keep-all reader stalls the participant's other topics in Cyclone
      // 0.10); backpressure is the actors' per-version pacing (docs/protocol.md).
      dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, DDS_SECS(1));
      dds_qset_history(qos, DDS_HISTORY_KEEP_ALL, 0);
      dds_qset_resource_limits(qos, 256, DDS_LENGTH_UNLIMITED, DDS_LENGTH_UNLIMITED);
      dds_qset_durability(qos, DDS_DURABILITY_VOLATILE);
      dds_qset_liveliness(qos, DDS_LIVELINESS_AUTOMATIC, DDS_SECS(1));
      break;
    case Topic::kPolicyWeights:
      // A late-joining actor gets the newest weights at once.
      SetReliableLatched(qos, 1);
      break;
    case Topic::kSampleRequest:
    case Topic::kSampleBatch:
      dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, DDS_SECS(10));
      dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 8);
      dds_qset_durability(qos, DDS_DURABILITY_VOLATILE);
      break;
    case Topic::kDemonstration:
      SetReliableLatched(qos, 0);
      break;
    case Topic::kMetrics:
      dds_qset_reliability(qos, DDS_RELIABILITY_BEST_EFFORT, 0);
      dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 16);
      dds_qset_durability(qos, DDS_DURABILITY_VOLATILE);
      dds_qset_liveliness(qos, DDS_LIVELINESS_AUTOMATIC, DDS_SECS(2));
      break;
    case Topic::kControl:
      SetReliableLatched(qos, 1);
      break;
  }
  return q;
}

}  // namespace

const char* TopicName(Topic topic) {
  switch (topic) {
    case Topic::kTrajectory: return "mixture_Trajectory";
    case Topic::kPolicyWeights: return "mixture_PolicyWeights";
    case Topic::kSampleRequest: return "mixture_SampleRequest";
    case Topic::kSampleBatch: return "mixture_SampleBatch";
    case Topic::kDemonstration: return "mixture_Demonstration";
    case Topic::kMetrics: return "mixture_Metrics";
    case Topic::kControl: return "mixture_Control";
  }
  return "?";
}

Status DdsStatus(dds_return_t rc, const std::string& what) {
  if (rc >= 0) return Status::Ok();
  const std::string msg = what + ": " + dds_strretcode(rc);
  switch (rc) {
    case DDS_RETCODE_TIMEOUT: return DeadlineExceededError(msg);
    case DDS_RETCODE_BAD_PARAMETER: return InvalidArgumentError(msg);
    case DDS_RETCODE_PRECONDITION_NOT_MET: return FailedPreconditionError(msg);
    default: return InternalError(msg);
  }
}

void Entity::Reset() {
  if (handle_ > 0) dds_delete(handle_);
  handle_ = 0;
}

std::string RunPartition(const std::string& run_id) { return "mixture." + run_id; }

int64_t NowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

StatusOr<std::unique_ptr<Participant>> Participant::Create(int domain,
                                                           const std::string& partition) {
  if (partition.empty()) return InvalidArgumentError("DDS partition must not be empty");
  RETURN_IF_ERROR(CheckProfile());
  std::unique_ptr<Participant> p(new Participant());
  const dds_entity_t pp =
      dds_create_participant(domain < 0 ? DDS_DOMAIN_DEFAULT : static_cast<dds_domainid_t>(domain),
                             nullptr, nullptr);
  if (pp < 0) {
    return DdsStatus(pp, "creating a DDS participant (check CYCLONEDDS_URI: " +
                             std::string(getenv("CYCLONEDDS_URI") ? getenv("CYCLONEDDS_URI")
                                                                  : "unset") + ")");
  }
  p->participant_ = Entity(pp);
  p->partition_ = partition;
  QosPtr q(dds_create_qos());
  dds_qset_partition1(q.get(), partition.c_str());
  p->publisher_ = dds_create_publisher(pp, q.get(), nullptr);
  RETURN_IF_ERROR(DdsStatus(p->publisher_, "creating a DDS publisher"));
  p->subscriber_ = dds_create_subscriber(pp, q.get(), nullptr);
  RETURN_IF_ERROR(DdsStatus(p->subscriber_, "creating a DDS subscriber"));
  return p;
}

namespace internal {

StatusOr<dds_entity_t> CreateTopic(const Participant& p, Topic topic,
                                   const dds_topic_descriptor_t* desc) {
  QosPtr q = TopicQos(topic);
  const dds_entity_t t = dds_create_topic(p.handle(), desc, TopicName(topic), q.get(), nullptr);
  RETURN_IF_ERROR(DdsStatus(t, std::string("creating topic ") + TopicName(topic)));
  return t;
}

StatusOr<dds_entity_t> CreateWriter(const Participant& p, dds_entity_t topic, Topic kind) {
  QosPtr q = TopicQos(kind);
  const dds_entity_t w = dds_create_writer(p.publisher(), topic, q.get(), nullptr);
  RETURN_IF_ERROR(DdsStatus(w, std::string("creating a writer on ") + TopicName(kind)));
  return w;
}

StatusOr<dds_entity_t> CreateReader(const Participant& p, dds_entity_t topic, Topic kind) {
  QosPtr q = TopicQos(kind);
  if (kind == Topic::kPolicyWeights || kind == Topic::kControl) {
    // Keyless: one instance for every writer. A reader keeps the last 4 samples, so that one
    // sample of another writer cannot replace the pinned writer's newest before the role takes
    // it (WriterPin, docs/security.md); writers keep 1 for late joiners.
    dds_qset_history(q.get(), DDS_HISTORY_KEEP_LAST, 4);
  }
  // Bounded readers of the topics a stranger could flood with new keys or samples (issue 30):
  // Metrics (keyed by source, keep-last 16: at most kMaxMetricsSources sources) and
  // Demonstration (keep-all: at most kMaxDemonstrationSamples waiting; the replay drains it).
  if (kind == Topic::kMetrics) {
    dds_qset_resource_limits(q.get(), 16 * kMaxMetricsSources, kMaxMetricsSources, 16);
  }
  if (kind == Topic::kDemonstration) {
    dds_qset_resource_limits(q.get(), kMaxDemonstrationSamples, 1024, kMaxDemonstrationSamples);
  }
  const dds_entity_t r = dds_create_reader(p.subscriber(), topic, q.get(), nullptr);
  RETURN_IF_ERROR(DdsStatus(r, std::string("creating a reader on ") + TopicName(kind)));
  return r;
}

Status Write(dds_entity_t writer, const void* sample, Topic kind) {
  return DdsStatus(dds_write(writer, sample), std::string("writing ") + TopicName(kind));
}

StatusOr<int> Take(dds_entity_t reader, int max,
                   const std::function<void(const void*, const SampleInfo&)>& fn) {
  constexpr int kBatch = 16;
  int total = 0;
  while (total < max) {
    void* samples[kBatch] = {nullptr};
    dds_sample_info_t infos[kBatch];
    const int want = std::min(kBatch, max - total);
    const dds_return_t n = dds_take(reader, samples, infos, want, want);
    RETURN_IF_ERROR(DdsStatus(n, "taking samples"));
    for (int i = 0; i < n; ++i) {
      SampleInfo info;
      info.valid_data = infos[i].valid_data;
      info.writer_gone = infos[i].instance_state != DDS_IST_ALIVE;
      info.source_timestamp_ns = infos[i].source_timestamp;
      info.publication_handle = infos[i].publication_handle;
      fn(samples[i], info);
    }
    if (n > 0) RETURN_IF_ERROR(DdsStatus(dds_return_loan(reader, samples, n), "returning a loan"));
    total += n;
    if (n < want) break;
  }
  return total;
}

Status WaitForData(dds_entity_t reader, int64_t timeout_ns, bool* ready) {
  *ready = false;
  const dds_entity_t ws = dds_create_waitset(dds_get_participant(reader));
  RETURN_IF_ERROR(DdsStatus(ws, "creating a waitset"));
  Entity owned_ws(ws);
  const dds_entity_t rc = dds_create_readcondition(reader, DDS_ANY_STATE);
  RETURN_IF_ERROR(DdsStatus(rc, "creating a read condition"));
  Entity owned_rc(rc);
  RETURN_IF_ERROR(DdsStatus(dds_waitset_attach(ws, rc, 0), "attaching a read condition"));
  const dds_return_t n = dds_waitset_wait(ws, nullptr, 0, timeout_ns);
  dds_waitset_detach(ws, rc);
  RETURN_IF_ERROR(DdsStatus(n, "waiting for samples"));
  *ready = n > 0;
  return Status::Ok();
}

StatusOr<int> MatchedReaders(dds_entity_t writer) {
  dds_publication_matched_status_t st;
  RETURN_IF_ERROR(DdsStatus(dds_get_publication_matched_status(writer, &st),
                            "reading the publication-matched status"));
  return static_cast<int>(st.current_count);
}

StatusOr<int> MatchedWriters(dds_entity_t reader) {
  dds_subscription_matched_status_t st;
  RETURN_IF_ERROR(DdsStatus(dds_get_subscription_matched_status(reader, &st),
                            "reading the subscription-matched status"));
  return static_cast<int>(st.current_count);
}

StatusOr<int> TotalMatchedReaders(dds_entity_t writer) {
  dds_publication_matched_status_t st;
  RETURN_IF_ERROR(DdsStatus(dds_get_publication_matched_status(writer, &st),
                            "reading the publication-matched status"));
  return static_cast<int>(st.total_count);
}

StatusOr<int> TotalMatchedWriters(dds_entity_t reader) {
  dds_subscription_matched_status_t st;
  RETURN_IF_ERROR(DdsStatus(dds_get_subscription_matched_status(reader, &st),
                            "reading the subscription-matched status"));
  return static_cast<int>(st.total_count);
}

bool IsMatchedWriter(dds_entity_t reader, uint64_t publication) {
  dds_builtintopic_endpoint_t* data = dds_get_matched_publication_data(reader, publication);
  if (data == nullptr) return false;
  dds_builtintopic_free_endpoint(data);
  return true;
}

namespace {
std::string GuidText(const dds_guid_t& guid) {
  static const char* const kHex = "0123456789abcdef";
  std::string out;
  for (const uint8_t b : guid.v) {
    out += kHex[b >> 4];
    out += kHex[b & 15];
  }
  return out;
}
}  // namespace

std::string EntityGuid(dds_entity_t entity) {
  dds_guid_t guid;
  if (dds_get_guid(entity, &guid) != DDS_RETCODE_OK) return "";
  return GuidText(guid);
}

std::string MatchedWriterGuid(dds_entity_t reader, uint64_t publication) {
  dds_builtintopic_endpoint_t* data = dds_get_matched_publication_data(reader, publication);
  if (data == nullptr) return "";
  const std::string text = GuidText(data->key);
  dds_builtintopic_free_endpoint(data);
  return text;
}

// Blocks on the writer's publication-matched status condition (a waitset), re-reading the
// count after each change; reading the status resets its trigger.
Status WaitForReaders(dds_entity_t writer, int count, int64_t timeout_ns) {
  const dds_time_t deadline = dds_time() + timeout_ns;
  RETURN_IF_ERROR(DdsStatus(dds_set_status_mask(writer, DDS_PUBLICATION_MATCHED_STATUS),
                            "setting a writer's status mask"));
  const dds_entity_t ws = dds_create_waitset(dds_get_participant(writer));
  RETURN_IF_ERROR(DdsStatus(ws, "creating a waitset"));
  Entity owned_ws(ws);
  RETURN_IF_ERROR(DdsStatus(dds_waitset_attach(ws, writer, 0), "attaching a writer"));
  while (true) {
    ASSIGN_OR_RETURN(int n, MatchedReaders(writer));
    if (n >= count) break;
    const dds_return_t woke = dds_waitset_wait_until(ws, nullptr, 0, deadline);
    RETURN_IF_ERROR(DdsStatus(woke, "waiting for matched readers"));
    if (woke == 0 && dds_time() >= deadline) {
      dds_waitset_detach(ws, writer);
      return DeadlineExceededError("only " + std::to_string(n) + " of " +
                                   std::to_string(count) + " readers matched");
    }
  }
  dds_waitset_detach(ws, writer);
  return Status::Ok();
}

Status WaitForAcks(dds_entity_t writer, int64_t timeout_ns) {
  return DdsStatus(dds_wait_for_acks(writer, timeout_ns), "waiting for acknowledgements");
}

}  // namespace internal
}  // namespace mixture::dds
