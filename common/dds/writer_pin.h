// Defence in depth without DDS Security (docs/security.md, "Without security"): a role takes
// PolicyWeights and Control from one writer only. The first writer whose valid sample is
// offered is pinned by its publication handle (SampleInfo::publication_handle); samples of
// other writers are held while the pinned writer is matched and refused (counted) when the
// pinned writer sends again or after kHoldSeconds; once the pinned writer is gone (deleted, or
// its participant's lease expired) the newest held sample re-pins its writer, so that a
// restarted learner (or stopper) is followed. A version rule refuses a sample whose version is
// more than max_jump above the last accepted one. This is not authentication: a writer that
// comes first wins the pin.
#pragma once

#include <chrono>
#include <cstdint>
#include <optional>
#include <utility>

#include "common/dds/dds.h"

namespace mixture::dds {

// PolicyWeights: a version more than this above the last accepted one is refused. A learner
// makes one version per iteration (or BC epoch), which takes tens of milliseconds at the very
// least; roles take weights at least every few minutes (eval's longest evaluations), so a
// real learner never gets near it.
inline constexpr int64_t kMaxWeightsVersionJump = 10000;

// The replay refuses a chunk tagged more than this above the newest weights it has: a learner's
// newest weights can reach an actor, and its chunks the replay, before they reach the replay
// (without a slack, legitimate chunks were refused under load in tests/run/defence_test.cc).
inline constexpr int64_t kChunkVersionSlack = 2;

// How long a sample of another writer is held while the pinned writer is matched: well past
// the 2 s participant lease of the shipped profiles, after which a dead writer is unmatched.
inline constexpr double kPinHoldSeconds = 10.0;

// Offer() each valid sample of a Take in order, then Resolve(). V is what the role keeps of an
// accepted sample. Not thread-safe (the role's one thread).
template <typename V>
class WriterPin {
 public:
  // max_jump < 0: no version rule (Control, whose generation is a wall clock).
  explicit WriterPin(int64_t max_jump) : max_jump_(max_jump) {}

  // `make()` builds the value; it is called only for a sample that is kept.
  using Clock = std::chrono::steady_clock;

  template <typename Make>
  void Offer(const SampleInfo& info, int64_t version, Make make, Clock::time_point now = Clock::now()) {
    const uint64_t writer = info.publication_handle;
    if (!pinned_ || writer == *pinned_) {
      if (!WithinJump(version)) return Refuse();
      if (held_) Refuse();  // the pinned writer lives on: the held sample was foreign
      held_.reset();
      Accept(writer, version, make());
      return;
    }
    if (held_) Refuse();  // a newer sample of another writer replaces it
    held_ = Held{writer, version, make(), now};
  }

  // The newest value accepted since the last call, if any: a held sample is accepted (its
  // writer pinned) when the pinned writer is no longer matched on `reader` (a dds::Reader, or
  // anything with IsMatchedWriter(uint64_t)) and the version rule holds, and refused after
  // kPinHoldSeconds otherwise.
  template <typename R>
  std::optional<V> Resolve(const R& reader, Clock::time_point now = Clock::now()) {
    if (held_) {
      if (!reader.IsMatchedWriter(*pinned_)) {
        Held h = std::move(*held_);
        held_.reset();
        if (WithinJump(h.version)) {
          Accept(h.writer, h.version, std::move(h.value));
          ++repins_;
        } else {
          Refuse();
        }
      } else if (std::chrono::duration<double>(now - held_->since).count() > kPinHoldSeconds) {
        held_.reset();
        Refuse();
      }
    }
    std::optional<V> out = std::move(newest_);
    newest_.reset();
    return out;
  }

  int64_t refused() const { return refused_; }
  int64_t repins() const { return repins_; }  // writers pinned after the first
  bool has_pinned() const { return pinned_.has_value(); }
  // True once, at the first call after the first refusal (the role logs that one).
  bool first_refusal() { return refused_ > 0 && !logged_ && (logged_ = true); }

 private:
  struct Held {
    uint64_t writer;
    int64_t version;
    V value;
    Clock::time_point since;
  };
  bool WithinJump(int64_t version) const {
    return max_jump_ < 0 || last_ < 0 || version <= last_ + max_jump_;
  }
  void Accept(uint64_t writer, int64_t version, V value) {
    pinned_ = writer;
    last_ = version;
    newest_ = std::move(value);
  }
  void Refuse() { ++refused_; }

  int64_t max_jump_;
  std::optional<uint64_t> pinned_;
  int64_t last_ = -1;  // the last accepted version (-1: none)
  std::optional<V> newest_;
  std::optional<Held> held_;
  int64_t refused_ = 0, repins_ = 0;
  bool logged_ = false;
};

}  // namespace mixture::dds
