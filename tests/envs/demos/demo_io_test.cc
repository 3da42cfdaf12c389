#include "envs/demos/demo_io.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>

#include "common/file_util.h"
#include "common/rng.h"
#include "envs/env.h"
#include "tests/envs/test_episodes.h"

namespace mixture::envs {
namespace {

using proto::DemoEpisode;
using proto::DemoHeader;

std::shared_ptr<const core::EnvSpec> Spec(const std::string& preset) {
  auto spec = core::MakeEnvSpec(preset);
  EXPECT_TRUE(spec.ok()) << spec.status().ToString();
  return *spec;
}

using testing_util::RandomEpisodes;

// Hand-rolled encoder of the documented layout, without any validation, so tests can build
// files whose records are intact (good CRCs) but whose content is wrong.
void PutFixed32(uint32_t v, std::string* out) {
  for (int b = 0; b < 4; ++b) out->push_back(static_cast<char>(v >> (8 * b)));
}
void PutRecord(const std::string& bytes, std::string* out) {
  uint64_t n = bytes.size();
  while (n >= 0x80) {
    out->push_back(static_cast<char>((n & 0x7F) | 0x80));
    n >>= 7;
  }
  out->push_back(static_cast<char>(n));
  out->append(bytes);
  PutFixed32(Crc32(bytes.data(), bytes.size()), out);
}
std::string RawFile(const DemoHeader& h, const std::vector<DemoEpisode>& episodes) {
  std::string out(kDemoMagic, kDemoMagicSize);
  PutFixed32(kDemoFormatVersion, &out);
  PutRecord(h.SerializeAsString(), &out);
  for (const auto& e : episodes) PutRecord(e.SerializeAsString(), &out);
  return out;
}

class DemoIoTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() / ("demo_io_test." + std::to_string(::getpid()));
    std::filesystem::create_directories(dir_);
    path_ = (dir_ / "pp_easy.demo").string();
    spec_ = Spec("pp_easy");
    header_ = MakeDemoHeader(*spec_, proto::DEMO_SOURCE_HEURISTIC, "test", 7);
    episodes_ = RandomEpisodes(spec_, 3, 11);
    ASSERT_TRUE(WriteDemoFile(path_, header_, episodes_).ok());
    auto bytes = ReadFile(path_);
    ASSERT_TRUE(bytes.ok());
    bytes_ = *bytes;
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  // A correctly counted header for `episodes`.
  DemoHeader Counted(DemoHeader h, const std::vector<DemoEpisode>& episodes) const {
    int64_t steps = 0;
    for (const auto& e : episodes) steps += e.length();
    h.set_num_episodes(static_cast<int64_t>(episodes.size()));
    h.set_num_steps(steps);
    return h;
  }

  void Put(const std::string& bytes) const {
    std::ofstream(path_, std::ios::binary | std::ios::trunc) << bytes;
  }

  // Reads `bytes` back and expects one error naming the file and a location.
  Status ExpectBad(const std::string& bytes, const core::EnvSpec* expected = nullptr) const {
    Put(bytes);
    auto read = ReadDemoFile(path_, expected);
    EXPECT_FALSE(read.ok());
    if (read.ok()) return Status::Ok();
    const std::string& m = read.status().message();
    EXPECT_NE(m.find(path_), std::string::npos) << m;
    EXPECT_TRUE(m.find("episode") != std::string::npos ||
                m.find("byte offset") != std::string::npos)
        << m;
    return read.status();
  }

  // Record start offsets (header first) of the good file.
  std::vector<size_t> RecordOffsets() const {
    std::vector<size_t> out;
    size_t pos = kDemoMagicSize + 4;
    while (pos < bytes_.size()) {
      out.push_back(pos);
      uint64_t len = 0;
      int shift = 0;
      uint8_t b;
      do {
        b = static_cast<uint8_t>(bytes_[pos++]);
        len |= uint64_t{b & 0x7Fu} << shift;
        shift += 7;
      } while (b & 0x80);
      pos += len + 4;
    }
    EXPECT_EQ(pos, bytes_.size());
    return out;
  }

  std::filesystem::path dir_;
  std::string path_;
  std::shared_ptr<const core::EnvSpec> spec_;
  DemoHeader header_;
  std::vector<DemoEpisode> episodes_;
  std::string bytes_;
};

TEST_F(DemoIoTest, RoundTripIsBitExact) {
  auto read = ReadDemoFile(path_, spec_.get());
  ASSERT_TRUE(read.ok()) << read.status().ToString();
  const DemoHeader want = Counted(header_, episodes_);
  EXPECT_EQ(read->header.SerializeAsString(), want.SerializeAsString());
  EXPECT_EQ(read->header.num_episodes(), 3);
  ASSERT_EQ(read->episodes.size(), episodes_.size());
  for (size_t k = 0; k < episodes_.size(); ++k) {
    const DemoEpisode& a = read->episodes[k];
    const DemoEpisode& b = episodes_[k];
    EXPECT_EQ(a.SerializeAsString(), b.SerializeAsString());
    ASSERT_EQ(a.obs_size(), b.obs_size());
    EXPECT_EQ(std::memcmp(a.obs().data(), b.obs().data(), sizeof(float) * a.obs_size()), 0);
  }
  // Writing what was read gives the same bytes.
  const std::string again = (dir_ / "again.demo").string();
  ASSERT_TRUE(WriteDemoFile(again, read->header, read->episodes).ok());
  EXPECT_EQ(*ReadFile(again), bytes_);
}

TEST_F(DemoIoTest, RoundTripKeepsUnusualFloatsAndMessages) {
  auto spec = Spec("pcp_easy");
  auto episodes = RandomEpisodes(spec, 2, 5, /*with_messages=*/true);
  episodes[0].set_obs(0, -0.0f);
  episodes[0].set_obs(1, std::numeric_limits<float>::denorm_min());
  episodes[1].set_obs(2, -core::kObsLimit);  // the observation range's bounds are kept
  episodes[1].set_obs(3, core::kObsLimit);
  const auto header = MakeDemoHeader(*spec, proto::DEMO_SOURCE_HUMAN, "kmeans:26", 1, core::kCommSize);
  ASSERT_TRUE(WriteDemoFile(path_, header, episodes).ok());
  auto read = ReadDemoFile(path_, spec.get());
  ASSERT_TRUE(read.ok()) << read.status().ToString();
  for (size_t k = 0; k < episodes.size(); ++k) {
    EXPECT_EQ(read->episodes[k].SerializeAsString(), episodes[k].SerializeAsString());
  }
  EXPECT_TRUE(std::signbit(read->episodes[0].obs(0)));
}

TEST_F(DemoIoTest, EmptyFileOfZeroEpisodesIsValid) {
  ASSERT_TRUE(WriteDemoFile(path_, header_, {}).ok());
  auto read = ReadDemoFile(path_);
  ASSERT_TRUE(read.ok()) << read.status().ToString();
  EXPECT_TRUE(read->episodes.empty());
}

TEST_F(DemoIoTest, MissingFileNamesIt) {
  const std::string missing = (dir_ / "nope.demo").string();
  auto read = ReadDemoFile(missing);
  ASSERT_FALSE(read.ok());
  EXPECT_EQ(read.status().code(), StatusCode::kNotFound);
  EXPECT_NE(read.status().message().find(missing), std::string::npos);
}

TEST_F(DemoIoTest, EveryTruncationFails) {
  for (size_t size = 0; size < bytes_.size(); ++size) {
    SCOPED_TRACE("truncated to " + std::to_string(size));
    ExpectBad(bytes_.substr(0, size));
  }
}

TEST_F(DemoIoTest, TruncationAtRecordBoundariesNamesTheMissingEpisode) {
  const std::vector<size_t> offsets = RecordOffsets();
  ASSERT_EQ(offsets.size(), 1 + episodes_.size());
  for (size_t k = 1; k < offsets.size(); ++k) {
    const Status st = ExpectBad(bytes_.substr(0, offsets[k]));
    EXPECT_EQ(st.code(), StatusCode::kDataLoss);
    EXPECT_NE(st.message().find("episode " + std::to_string(k - 1)), std::string::npos)
        << st.message();
  }
}

TEST_F(DemoIoTest, EveryFlippedByteFails) {
  for (size_t pos = 0; pos < bytes_.size(); ++pos) {
    for (int mask : {0x01, 0x80, 0xFF}) {
      SCOPED_TRACE("byte " + std::to_string(pos) + " ^ " + std::to_string(mask));
      std::string bad = bytes_;
      bad[pos] = static_cast<char>(bad[pos] ^ mask);
      ExpectBad(bad);
    }
  }
}

TEST_F(DemoIoTest, CorruptEpisodeNamesItsIndexAndOffset) {
  const std::vector<size_t> offsets = RecordOffsets();
  std::string bad = bytes_;
  bad[offsets[2] + 5] ^= 0x10;  // inside episode 1's message bytes
  const Status st = ExpectBad(bad);
  EXPECT_NE(st.message().find("episode 1"), std::string::npos) << st.message();
  EXPECT_NE(st.message().find("byte offset " + std::to_string(offsets[2])), std::string::npos)
      << st.message();
  EXPECT_NE(st.message().find("CRC"), std::string::npos) << st.message();
}

TEST_F(DemoIoTest, WrongMagicAndVersion) {
  std::string bad = bytes_;
  bad[0] = 'X';
  EXPECT_NE(ExpectBad(bad).message().find("magic"), std::string::npos);
  ExpectBad("MXDEMO\n\r" + bytes_.substr(8));
  ExpectBad("hello");
  ExpectBad("");
  bad = bytes_;
  bad[kDemoMagicSize] = 2;  // version 2
  EXPECT_NE(ExpectBad(bad).message().find("version 2"), std::string::npos);
}

TEST_F(DemoIoTest, TrailingBytesFail) {
  const Status st = ExpectBad(bytes_ + "xyz");
  EXPECT_NE(st.message().find("byte offset " + std::to_string(bytes_.size())), std::string::npos)
      << st.message();
  ExpectBad(bytes_ + std::string(1, '\0'));
  // A whole extra, intact episode record is trailing data too.
  std::string extra = bytes_;
  PutRecord(episodes_[0].SerializeAsString(), &extra);
  ExpectBad(extra);
}

TEST_F(DemoIoTest, HeaderCountsMustMatchTheEpisodes) {
  DemoHeader h = Counted(header_, episodes_);
  h.set_num_episodes(4);
  EXPECT_NE(ExpectBad(RawFile(h, episodes_)).message().find("episode 3"), std::string::npos);
  h.set_num_episodes(2);
  ExpectBad(RawFile(h, episodes_));
  h = Counted(header_, episodes_);
  h.set_num_steps(h.num_steps() + 1);
  ExpectBad(RawFile(h, episodes_));
  h.set_num_steps(h.num_steps() - 2);
  EXPECT_NE(ExpectBad(RawFile(h, episodes_)).message().find("episode 2"), std::string::npos);
}

TEST_F(DemoIoTest, BadEpisodeContentFailsWithItsIndex) {
  const DemoHeader h = Counted(header_, episodes_);
  auto expect_bad_episode = [&](const std::function<void(DemoEpisode*)>& corrupt) {
    std::vector<DemoEpisode> eps = episodes_;
    corrupt(&eps[1]);
    DemoHeader counted = Counted(header_, eps);
    const Status st = ExpectBad(RawFile(counted, eps));
    EXPECT_NE(st.message().find("episode 1"), std::string::npos) << st.message();
    EXPECT_FALSE(WriteDemoFile((dir_ / "w.demo").string(), h, eps).ok());
    EXPECT_FALSE(std::filesystem::exists(dir_ / "w.demo"));
  };
  expect_bad_episode([](DemoEpisode* e) { e->mutable_obs()->RemoveLast(); });
  expect_bad_episode([](DemoEpisode* e) { e->add_obs(0.5f); });
  expect_bad_episode([](DemoEpisode* e) { e->mutable_actions()->RemoveLast(); });
  expect_bad_episode([](DemoEpisode* e) { e->set_length(e->length() + 1); });
  expect_bad_episode([](DemoEpisode* e) { e->set_length(0); });
  expect_bad_episode([](DemoEpisode* e) { e->set_length(21); });  // beyond the cap of 20
  expect_bad_episode([](DemoEpisode* e) { e->set_actions(0, 5); });
  expect_bad_episode([](DemoEpisode* e) { e->set_actions(e->actions_size() - 1, -1); });
  expect_bad_episode([](DemoEpisode* e) { e->set_obs(3, std::nanf("")); });
  expect_bad_episode(
      [](DemoEpisode* e) { e->set_obs(4, -std::numeric_limits<float>::infinity()); });
  expect_bad_episode([](DemoEpisode* e) {  // messages without with_comm
    for (int k = 0; k < e->actions_size(); ++k) e->add_messages(0);
  });
}

TEST_F(DemoIoTest, BadMessagesWithComm) {
  const DemoHeader comm = MakeDemoHeader(*spec_, proto::DEMO_SOURCE_HEURISTIC, "t", 0, core::kCommSize);
  std::vector<DemoEpisode> eps = RandomEpisodes(spec_, 2, 3, /*with_messages=*/true);
  ASSERT_TRUE(WriteDemoFile(path_, comm, eps).ok());
  eps[1].set_messages(2, core::kCommSize);
  EXPECT_NE(ExpectBad(RawFile(Counted(comm, eps), eps)).message().find("episode 1"),
            std::string::npos);
  eps[1].set_messages(2, 0);
  eps[1].mutable_messages()->RemoveLast();
  ExpectBad(RawFile(Counted(comm, eps), eps));
}

TEST_F(DemoIoTest, UnparsableRecordsWithGoodCrc) {
  std::string raw(kDemoMagic, kDemoMagicSize);
  PutFixed32(kDemoFormatVersion, &raw);
  PutRecord("\x07\x01\x02", &raw);  // wire type 7 does not exist
  EXPECT_NE(ExpectBad(raw).message().find("header"), std::string::npos);
  raw = RawFile(Counted(header_, episodes_), {episodes_[0], episodes_[1]});
  PutRecord("\xff\xff\xff", &raw);
  EXPECT_NE(ExpectBad(raw).message().find("episode 2"), std::string::npos);
}

TEST_F(DemoIoTest, InvalidHeaders) {
  DemoHeader h = Counted(header_, episodes_);
  h.clear_classes();
  ExpectBad(RawFile(h, episodes_));
  h = Counted(header_, episodes_);
  h.set_with_comm(true);  // comm_size 0
  ExpectBad(RawFile(h, episodes_));
  h = Counted(header_, episodes_);
  h.mutable_classes(0)->set_num_actions(0);
  ExpectBad(RawFile(h, episodes_));
  h = Counted(header_, episodes_);
  h.set_max_steps(0);
  ExpectBad(RawFile(h, episodes_));
  EXPECT_FALSE(WriteDemoFile(path_ + "2", h, episodes_).ok());
}

// Files with good CRCs whose contents no env could produce (issue 15 §3): each refused naming
// the file and the field, with or without an expected spec.
TEST_F(DemoIoTest, ImpossibleContentsWithGoodCrcs) {
  auto expect = [&](const std::string& bytes, const std::string& field) {
    for (const core::EnvSpec* expected : {static_cast<const core::EnvSpec*>(nullptr), spec_.get()}) {
      const Status st = ExpectBad(bytes, expected);
      EXPECT_NE(st.message().find(field), std::string::npos) << st.message();
    }
  };
  std::vector<DemoEpisode> eps = episodes_;
  eps[1].set_obs(2, 1e6f);  // positions are in [-1, 1], vision cells 0 or 1
  expect(RawFile(Counted(header_, eps), eps), "obs value");
  eps[1].set_obs(2, -1.5f);
  expect(RawFile(Counted(header_, eps), eps), "outside the env's [-1, 1]");
  eps[1].set_obs(2, 1.0f);
  Put(RawFile(Counted(header_, eps), eps));
  EXPECT_TRUE(ReadDemoFile(path_).ok());  // the bounds themselves are values the env writes

  DemoHeader h = Counted(header_, episodes_);
  h.set_max_steps(std::numeric_limits<int32_t>::max());  // the cap of 2^31 - 1
  expect(RawFile(h, episodes_), "max_steps");
  h = Counted(header_, episodes_);
  h.set_preset("pp_galactic");  // a preset this build does not know
  const Status st = ExpectBad(RawFile(h, episodes_));
  EXPECT_NE(st.message().find("preset: unknown env preset 'pp_galactic'"), std::string::npos)
      << st.message();
  h = Counted(header_, episodes_);
  h.set_map_size(1000);
  expect(RawFile(h, episodes_), "map 1000");
  h = Counted(header_, episodes_);
  h.set_n_fires(-3);
  expect(RawFile(h, episodes_), "n_fires");
  const DemoHeader comm = MakeDemoHeader(*spec_, proto::DEMO_SOURCE_HEURISTIC, "t", 0, 1 << 30);
  std::vector<DemoEpisode> with_messages = RandomEpisodes(spec_, 2, 3, /*with_messages=*/true);
  expect(RawFile(Counted(comm, with_messages), with_messages), "comm_size");
}

TEST_F(DemoIoTest, ExpectedSpecMismatch) {
  // Preset.
  Status st = ExpectBad(bytes_, Spec("pp_medium").get());
  EXPECT_EQ(st.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(st.message().find("pp_medium"), std::string::npos) << st.message();
  // Same preset name but another class layout or observation size.
  DemoHeader h = Counted(header_, episodes_);
  h.mutable_classes(0)->set_count(4);
  ExpectBad(RawFile(h, episodes_), spec_.get());
  h = Counted(header_, episodes_);
  h.mutable_classes(0)->set_obs_size(6);
  ExpectBad(RawFile(h, episodes_), spec_.get());
  h = Counted(header_, episodes_);
  h.mutable_classes(0)->set_name("capture");
  ExpectBad(RawFile(h, episodes_), spec_.get());
  h = Counted(header_, episodes_);
  h.set_vision(1);
  ExpectBad(RawFile(h, episodes_), spec_.get());
  // Without an expected spec the original file is fine; a different cap is allowed (§4.5).
  Put(bytes_);
  EXPECT_TRUE(ReadDemoFile(path_).ok());
  auto longer = core::MakeEnvSpec("pp_easy", core::EnvOptions{0, 40});
  ASSERT_TRUE(longer.ok());
  EXPECT_TRUE(ReadDemoFile(path_, longer->get()).ok());
}

TEST_F(DemoIoTest, WriteFillsCountsAndIsAtomic) {
  DemoHeader h = header_;
  h.set_num_episodes(99);
  h.set_num_steps(12345);
  ASSERT_TRUE(WriteDemoFile(path_, h, episodes_).ok());
  auto read = ReadDemoFile(path_);
  ASSERT_TRUE(read.ok());
  EXPECT_EQ(read->header.num_episodes(), 3);
  int64_t steps = 0;
  for (const auto& e : episodes_) steps += e.length();
  EXPECT_EQ(read->header.num_steps(), steps);
  int files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir_)) {
    (void)entry;
    ++files;
  }
  EXPECT_EQ(files, 1);  // no temporary left behind
}

TEST(MakeDemoHeaderTest, DescribesTheSpec) {
  auto spec = Spec("fc_medium");
  const DemoHeader h = MakeDemoHeader(*spec, proto::DEMO_SOURCE_HEURISTIC, "heuristic:fc", 42);
  EXPECT_EQ(h.preset(), "fc_medium");
  ASSERT_EQ(h.classes_size(), 2);
  EXPECT_EQ(h.classes(0).name(), "perception");
  EXPECT_EQ(h.classes(1).count(), 3);
  EXPECT_EQ(h.classes(1).num_actions(), 6);
  EXPECT_EQ(h.max_steps(), spec->max_steps);
  EXPECT_EQ(h.n_fires(), 1);
  EXPECT_FALSE(h.with_comm());
  EXPECT_EQ(h.seed(), 42u);
  EXPECT_TRUE(ValidateDemoHeader(h).ok());
  EXPECT_TRUE(CheckDemoHeaderMatchesSpec(h, *spec).ok());
}

}  // namespace
}  // namespace mixture::envs
