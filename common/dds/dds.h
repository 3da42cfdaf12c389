// A thin RAII layer over the Cyclone DDS C API — the only code of mixture that calls dds_*.
// A Participant owns its whole entity tree (topics, publisher, subscriber, readers, writers:
// deleting it deletes them); its publisher and subscriber live in the run's partition, so two
// runs on one domain never see each other's samples. Typed Writer<T>/Reader<T> take the
// idlc-generated C structs; the QoS of every topic is chosen in one place (TopicQos in
// dds.cc, documented in docs/protocol.md). Every negative return code becomes a Status
// carrying dds_strretcode's text.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <dds/dds.h>

#include "common/status.h"
#include "idl/mixture.h"

namespace mixture::dds {

enum class Topic { kTrajectory, kPolicyWeights, kSampleRequest, kSampleBatch, kDemonstration,
                   kMetrics, kControl };

const char* TopicName(Topic topic);

// Maps a generated C type to its topic.
template <typename T> struct TopicOf;
template <> struct TopicOf<mixture_msg_Trajectory> {
  static constexpr Topic kTopic = Topic::kTrajectory;
  static const dds_topic_descriptor_t* Descriptor() { return &mixture_msg_Trajectory_desc; }
};
template <> struct TopicOf<mixture_msg_PolicyWeights> {
  static constexpr Topic kTopic = Topic::kPolicyWeights;
  static const dds_topic_descriptor_t* Descriptor() { return &mixture_msg_PolicyWeights_desc; }
};
template <> struct TopicOf<mixture_msg_SampleRequest> {
  static constexpr Topic kTopic = Topic::kSampleRequest;
  static const dds_topic_descriptor_t* Descriptor() { return &mixture_msg_SampleRequest_desc; }
};
template <> struct TopicOf<mixture_msg_SampleBatch> {
  static constexpr Topic kTopic = Topic::kSampleBatch;
  static const dds_topic_descriptor_t* Descriptor() { return &mixture_msg_SampleBatch_desc; }
};
template <> struct TopicOf<mixture_msg_Demonstration> {
  static constexpr Topic kTopic = Topic::kDemonstration;
  static const dds_topic_descriptor_t* Descriptor() { return &mixture_msg_Demonstration_desc; }
};
template <> struct TopicOf<mixture_msg_Metrics> {
  static constexpr Topic kTopic = Topic::kMetrics;
  static const dds_topic_descriptor_t* Descriptor() { return &mixture_msg_Metrics_desc; }
};
template <> struct TopicOf<mixture_msg_Control> {
  static constexpr Topic kTopic = Topic::kControl;
  static const dds_topic_descriptor_t* Descriptor() { return &mixture_msg_Control_desc; }
};

// The bounds of the Metrics and Demonstration readers (resource limits, docs/protocol.md): a
// Metrics reader keeps at most this many sources (a run has at most 256 actors), a
// Demonstration reader at most this many samples not yet taken.
inline constexpr int32_t kMaxMetricsSources = 1024;
inline constexpr int32_t kMaxDemonstrationSamples = 4096;

// A Status from a dds_* return code (Ok when >= 0).
Status DdsStatus(dds_return_t rc, const std::string& what);

// An owned entity handle: deleted (with its children) on destruction. Move-only.
class Entity {
 public:
  Entity() = default;
  explicit Entity(dds_entity_t handle) : handle_(handle) {}
  ~Entity() { Reset(); }
  Entity(Entity&& o) noexcept : handle_(o.handle_) { o.handle_ = 0; }
  Entity& operator=(Entity&& o) noexcept {
    if (this != &o) { Reset(); handle_ = o.handle_; o.handle_ = 0; }
    return *this;
  }
  Entity(const Entity&) = delete;
  Entity& operator=(const Entity&) = delete;
  dds_entity_t get() const { return handle_; }
  // Gives up ownership (the parent deletes it).
  dds_entity_t release() { dds_entity_t h = handle_; handle_ = 0; return h; }
  void Reset();

 private:
  dds_entity_t handle_ = 0;
};

// What a reader saw of one sample: data, or the loss of an instance's last writer.
struct SampleInfo {
  bool valid_data = false;
  bool writer_gone = false;          // instance NOT_ALIVE_NO_WRITERS / DISPOSED
  int64_t source_timestamp_ns = 0;
  uint64_t publication_handle = 0;   // identifies the writer
};

class Participant;

namespace internal {
StatusOr<dds_entity_t> CreateTopic(const Participant& p, Topic topic,
                                   const dds_topic_descriptor_t* desc);
StatusOr<dds_entity_t> CreateWriter(const Participant& p, dds_entity_t topic, Topic kind);
StatusOr<dds_entity_t> CreateReader(const Participant& p, dds_entity_t topic, Topic kind);
Status Write(dds_entity_t writer, const void* sample, Topic kind);
// Takes up to `max` samples on loan and calls `fn` for each; returns the number taken.
StatusOr<int> Take(dds_entity_t reader, int max,
                   const std::function<void(const void*, const SampleInfo&)>& fn);
Status WaitForData(dds_entity_t reader, int64_t timeout_ns, bool* ready);
Status WaitForReaders(dds_entity_t writer, int count, int64_t timeout_ns);
Status WaitForAcks(dds_entity_t writer, int64_t timeout_ns);
StatusOr<int> MatchedReaders(dds_entity_t writer);
StatusOr<int> MatchedWriters(dds_entity_t reader);
// Matches since creation (DDS total_count): a peer that went away and came back counts twice.
StatusOr<int> TotalMatchedReaders(dds_entity_t writer);
StatusOr<int> TotalMatchedWriters(dds_entity_t reader);
// Whether the writer with instance handle `publication` is matched with `reader` now (false
// once it is gone: deleted, or its participant's lease expired).
bool IsMatchedWriter(dds_entity_t reader, uint64_t publication);
// The GUID of an entity (32 hex digits), or "" when DDS cannot give it.
std::string EntityGuid(dds_entity_t entity);
// The GUID of the writer with instance handle `publication` matched with `reader` ("" when it
// is not matched).
std::string MatchedWriterGuid(dds_entity_t reader, uint64_t publication);
}  // namespace internal

// A domain participant with one publisher and one subscriber in `partition`.
class Participant {
 public:
  // domain: a DDS domain id, or -1 for the configured default. The Cyclone configuration
  // comes from CYCLONEDDS_URI (deploy/env.sh points it at deploy/cyclonedds.xml).
  static StatusOr<std::unique_ptr<Participant>> Create(int domain, const std::string& partition);

  dds_entity_t handle() const { return participant_.get(); }
  dds_entity_t publisher() const { return publisher_; }
  dds_entity_t subscriber() const { return subscriber_; }
  const std::string& partition() const { return partition_; }

 private:
  Participant() = default;
  Entity participant_;
  dds_entity_t publisher_ = 0, subscriber_ = 0;  // children of participant_
  std::string partition_;
};

template <typename T>
class Writer {
 public:
  static StatusOr<Writer> Create(const Participant& p) {
    ASSIGN_OR_RETURN(dds_entity_t topic, internal::CreateTopic(p, TopicOf<T>::kTopic,
                                                               TopicOf<T>::Descriptor()));
    ASSIGN_OR_RETURN(dds_entity_t w, internal::CreateWriter(p, topic, TopicOf<T>::kTopic));
    return Writer(w);
  }
  Writer() = default;
  // Blocks while the reliable history is full (backpressure) up to the topic's blocking
  // time; then returns DeadlineExceeded and the caller may retry.
  Status Write(const T& sample) const { return internal::Write(w_.get(), &sample, TopicOf<T>::kTopic); }
  // Write, retried while it times out (a full reader applies backpressure) until
  // `give_up()` returns true; then the last DeadlineExceeded is returned. Any other error
  // returns at once.
  template <typename GiveUp>
  Status WriteRetrying(const T& sample, GiveUp give_up) const {
    while (true) {
      Status st = Write(sample);
      if (st.code() != StatusCode::kDeadlineExceeded || give_up()) return st;
    }
  }
  // Blocks until `count` readers are matched (DeadlineExceeded after the timeout).
  Status WaitForReaders(int count, int64_t timeout_ns) const {
    return internal::WaitForReaders(w_.get(), count, timeout_ns);
  }
  // Blocks until every matched reliable reader acknowledged every sample written so far
  // (dds_wait_for_acks); DeadlineExceeded after the timeout. With no reader matched it
  // returns at once: call WaitForReaders first when a reader must get the samples.
  Status WaitForAcks(int64_t timeout_ns) const { return internal::WaitForAcks(w_.get(), timeout_ns); }
  StatusOr<int> MatchedReaders() const { return internal::MatchedReaders(w_.get()); }
  // Readers matched since creation (a restarted reader process counts again).
  StatusOr<int> TotalMatchedReaders() const { return internal::TotalMatchedReaders(w_.get()); }
  // This writer's GUID (32 hex digits): what a reader's MatchedWriterGuid gives for its samples.
  std::string Guid() const { return internal::EntityGuid(w_.get()); }

 private:
  explicit Writer(dds_entity_t w) : w_(w) {}
  Entity w_;
};

template <typename T>
class Reader {
 public:
  static StatusOr<Reader> Create(const Participant& p) {
    ASSIGN_OR_RETURN(dds_entity_t topic, internal::CreateTopic(p, TopicOf<T>::kTopic,
                                                               TopicOf<T>::Descriptor()));
    ASSIGN_OR_RETURN(dds_entity_t r, internal::CreateReader(p, topic, TopicOf<T>::kTopic));
    return Reader(r);
  }
  Reader() = default;
  // Takes up to `max` samples (data and writer-loss notices) and calls fn for each; the
  // sample is only valid inside the call.
  StatusOr<int> Take(int max, const std::function<void(const T&, const SampleInfo&)>& fn) const {
    return internal::Take(r_.get(), max, [&](const void* s, const SampleInfo& i) {
      fn(*static_cast<const T*>(s), i);
    });
  }
  // Waits until a sample (or notice) is available or the timeout passes; *ready says which.
  Status Wait(int64_t timeout_ns, bool* ready) const {
    return internal::WaitForData(r_.get(), timeout_ns, ready);
  }
  StatusOr<int> MatchedWriters() const { return internal::MatchedWriters(r_.get()); }
  // Writers matched since creation (a restarted writer process counts again).
  StatusOr<int> TotalMatchedWriters() const { return internal::TotalMatchedWriters(r_.get()); }
  // Whether the writer of SampleInfo::publication_handle `publication` is still matched.
  bool IsMatchedWriter(uint64_t publication) const {
    return internal::IsMatchedWriter(r_.get(), publication);
  }
  // The GUID of the matched writer of SampleInfo::publication_handle `publication` ("" if gone).
  std::string MatchedWriterGuid(uint64_t publication) const {
    return internal::MatchedWriterGuid(r_.get(), publication);
  }
  dds_entity_t handle() const { return r_.get(); }

 private:
  explicit Reader(dds_entity_t r) : r_(r) {}
  Entity r_;
};

// Points a generated sequence at caller-owned memory (no copy; the sequence must not be freed
// by DDS: _release = false).
template <typename Seq, typename V>
void Borrow(Seq* seq, const std::vector<V>& values) {
  seq->_buffer = const_cast<decltype(seq->_buffer)>(
      reinterpret_cast<const std::remove_pointer_t<decltype(seq->_buffer)>*>(values.data()));
  seq->_length = seq->_maximum = static_cast<uint32_t>(values.size());
  seq->_release = false;
}
template <typename V, typename Seq>
std::vector<V> CopyOut(const Seq& seq) {
  return std::vector<V>(seq._buffer, seq._buffer + seq._length);
}

// Copies `s` into a bounded IDL string field of size N (truncating).
template <size_t N>
void SetString(char (&field)[N], const std::string& s) {
  const size_t n = s.size() < N - 1 ? s.size() : N - 1;
  s.copy(field, n);
  field[n] = '\0';
}

// Partition of a run ("mixture.<run_id>").
std::string RunPartition(const std::string& run_id);
int64_t NowNs();  // wall clock

}  // namespace mixture::dds
