// WriterPin (common/dds/writer_pin.h) on its own, with a made-up reader and clock: the first
// writer is pinned, another writer's sample is held and refused when the pinned writer sends
// again or after the hold, a gone writer is replaced by the newest held one (a restarted
// learner), and the version rule refuses jumps, also at a re-pin.
#include <gtest/gtest.h>

#include <set>

#include "common/dds/writer_pin.h"

namespace mixture {
namespace {

using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;
using std::chrono::seconds;

struct FakeReader {
  std::set<uint64_t> matched;
  bool IsMatchedWriter(uint64_t h) const { return matched.count(h) > 0; }
};

dds::SampleInfo From(uint64_t writer) {
  dds::SampleInfo i;
  i.valid_data = true;
  i.publication_handle = writer;
  return i;
}

TEST(WriterPin, PinsTheFirstWriterAndRefusesAnotherWhenThePinnedOneSendsAgain) {
  FakeReader r{{1, 2}};
  dds::WriterPin<int64_t> pin(100);
  const Clock::time_point t0{};
  pin.Offer(From(1), 5, [] { return int64_t{5}; }, t0);
  EXPECT_EQ(pin.Resolve(r, t0), std::optional<int64_t>(5));
  EXPECT_TRUE(pin.has_pinned());
  pin.Offer(From(2), 6, [] { return int64_t{6}; }, t0);  // held: writer 1 is matched
  EXPECT_EQ(pin.Resolve(r, t0 + seconds(1)), std::nullopt);
  EXPECT_EQ(pin.refused(), 0);
  pin.Offer(From(1), 7, [] { return int64_t{7}; }, t0 + seconds(2));  // the pinned one lives on
  EXPECT_EQ(pin.refused(), 1);
  EXPECT_TRUE(pin.first_refusal());
  EXPECT_FALSE(pin.first_refusal());
  EXPECT_EQ(pin.Resolve(r, t0 + seconds(2)), std::optional<int64_t>(7));
}

TEST(WriterPin, AHeldSampleIsRefusedAfterTheHoldWhileThePinnedWriterIsMatched) {
  FakeReader r{{1, 2}};
  dds::WriterPin<int64_t> pin(100);
  const Clock::time_point t0{};
  pin.Offer(From(1), 1, [] { return int64_t{1}; }, t0);
  ASSERT_TRUE(pin.Resolve(r, t0));
  pin.Offer(From(2), 2, [] { return int64_t{2}; }, t0);
  EXPECT_EQ(pin.Resolve(r, t0 + milliseconds(9900)), std::nullopt);
  EXPECT_EQ(pin.refused(), 0) << "still held within the hold";
  EXPECT_EQ(pin.Resolve(r, t0 + milliseconds(10100)), std::nullopt);
  EXPECT_EQ(pin.refused(), 1) << "refused once the hold passed";
  r.matched.erase(1);  // nothing is held any more: nothing to re-pin
  EXPECT_EQ(pin.Resolve(r, t0 + seconds(11)), std::nullopt);
  EXPECT_EQ(pin.repins(), 0);
}

TEST(WriterPin, ANewerSampleOfAnotherWriterReplacesTheHeldOneAndIsPinnedOnceTheOldWriterIsGone) {
  FakeReader r{{1, 2, 3}};
  dds::WriterPin<int64_t> pin(100);
  const Clock::time_point t0{};
  pin.Offer(From(1), 10, [] { return int64_t{10}; }, t0);
  ASSERT_TRUE(pin.Resolve(r, t0));
  pin.Offer(From(2), 11, [] { return int64_t{11}; }, t0);
  pin.Offer(From(3), 12, [] { return int64_t{12}; }, t0);  // replaces writer 2's: refused
  EXPECT_EQ(pin.refused(), 1);
  r.matched.erase(1);  // the learner was killed; its restart (writer 3) is followed
  EXPECT_EQ(pin.Resolve(r, t0 + seconds(3)), std::optional<int64_t>(12));
  EXPECT_EQ(pin.repins(), 1);
  pin.Offer(From(3), 13, [] { return int64_t{13}; }, t0 + seconds(4));
  EXPECT_EQ(pin.Resolve(r, t0 + seconds(4)), std::optional<int64_t>(13));
}

TEST(WriterPin, VersionJumpsAreRefusedFromThePinnedWriterAndAtARepin) {
  FakeReader r{{1, 2}};
  dds::WriterPin<int64_t> pin(100);
  const Clock::time_point t0{};
  pin.Offer(From(1), 50, [] { return int64_t{50}; }, t0);
  ASSERT_TRUE(pin.Resolve(r, t0));
  pin.Offer(From(1), 151, [] { return int64_t{151}; }, t0);  // 101 above the last: refused
  EXPECT_EQ(pin.refused(), 1);
  EXPECT_EQ(pin.Resolve(r, t0), std::nullopt);
  pin.Offer(From(1), 150, [] { return int64_t{150}; }, t0);  // exactly the jump: taken
  EXPECT_EQ(pin.Resolve(r, t0), std::optional<int64_t>(150));
  pin.Offer(From(2), 1000000, [] { return int64_t{1000000}; }, t0);
  r.matched.erase(1);
  EXPECT_EQ(pin.Resolve(r, t0 + seconds(1)), std::nullopt) << "a re-pin keeps the version rule";
  EXPECT_EQ(pin.refused(), 2);
  EXPECT_EQ(pin.repins(), 0);
  // A restarted learner from an older checkpoint (a lower version) is followed.
  pin.Offer(From(2), 120, [] { return int64_t{120}; }, t0 + seconds(2));
  EXPECT_EQ(pin.Resolve(r, t0 + seconds(2)), std::optional<int64_t>(120));
}

TEST(WriterPin, WithoutAVersionRuleAnyVersionIsTaken) {
  FakeReader r{{1}};
  dds::WriterPin<int64_t> pin(-1);  // Control: a wall-clock generation
  pin.Offer(From(1), 1, [] { return int64_t{1}; });
  pin.Offer(From(1), INT64_MAX, [] { return INT64_MAX; });
  EXPECT_EQ(pin.Resolve(r), std::optional<int64_t>(INT64_MAX));
  EXPECT_EQ(pin.refused(), 0);
}

}  // namespace
}  // namespace mixture
