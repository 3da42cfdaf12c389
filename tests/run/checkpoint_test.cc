// The resume state (RUN_DIR/state) against outside failures: every file's size and CRC-32 in
// the manifest and checked on resume, a checkpoint of another model refused before it is
// loaded, older checkpoints (no checksums) still resumed, and a disk that fills up while the
// checkpoint is written: one line naming the cause, the previous state/ intact and resumable.
#include <fcntl.h>
#include <sys/mount.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>

#include <google/protobuf/text_format.h>
#include <gtest/gtest.h>

#include "checkpoint.pb.h"
#include "common/file_util.h"
#include "common/text_proto.h"
#include "core/env_spec.h"
#include "learner/learner.h"
#include "model/compute_threads.h"
#include "run/trainer.h"

namespace mixture {
namespace {

namespace fs = std::filesystem;

std::string TempDir(const std::string& name) {
  const std::string dir =
      (fs::temp_directory_path() / ("mixture_ckpt_" + name + "_" + std::to_string(getpid())))
          .string();
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

// A MARL run on pp_easy small enough for a second (no demonstrations, few evaluation episodes)
// that stops after `stop_after` iterations with its state saved.
run::TrainOptions SmallRun(const std::string& out, int stop_after, bool resume = false) {
  run::TrainOptions o;
  o.config = *core::ReferenceTrainerConfig("pp_easy", core::Method::kMarl);
  o.config.iterations = 6;
  o.config.rollout_steps = 128;
  o.config.num_envs = 2;
  o.config.epochs = 1;
  o.config.eval_every = 100;  // only the untrained evaluation: best/ is written once
  o.config.eval_episodes = 2;
  o.config.final_repeats = 1;
  o.out_dir = out;
  o.progress = false;
  o.stop_after = stop_after;
  o.resume = resume;
  return o;
}

proto::CheckpointManifest Manifest(const std::string& run) {
  proto::CheckpointManifest m;
  EXPECT_TRUE(LoadTextProto(run + "/state/manifest.pbtxt", &m).ok());
  return m;
}

void FlipByte(const std::string& path, size_t offset) {
  std::string bytes = *ReadFile(path);
  ASSERT_LT(offset, bytes.size());
  bytes[offset] = static_cast<char>(bytes[offset] ^ 0x20);
  std::ofstream(path, std::ios::binary | std::ios::trunc) << bytes;
}

class Checkpoint : public ::testing::Test {
 protected:
  void SetUp() override { model::SetComputeThreads(1); }
};

TEST_F(Checkpoint, ManifestRecordsEveryFileAndAChangedByteIsRefused) {
  const std::string run = TempDir("crc") + "/run";
  ASSERT_TRUE(run::Train(SmallRun(run, 1)).ok());
  const proto::CheckpointManifest m = Manifest(run);
  EXPECT_EQ(m.format_version(), 2);
  ASSERT_GE(m.files_size(), 4);  // policy, critic, their optimisers, state.pt
  for (const proto::StateFile& f : m.files()) {
    const std::string bytes = *ReadFile(run + "/state/" + f.name());
    EXPECT_EQ(f.size(), bytes.size()) << f.name();
    EXPECT_EQ(f.crc32(), Crc32(bytes.data(), bytes.size())) << f.name();
  }
  // One flipped byte in the middle of the policy's archive: the resume names the file.
  const std::string policy = run + "/state/policy.pt";
  FlipByte(policy, fs::file_size(policy) / 2);
  auto resumed = run::Train(SmallRun(run, 1, /*resume=*/true));
  ASSERT_FALSE(resumed.ok());
  EXPECT_EQ(resumed.status().code(), StatusCode::kDataLoss);
  EXPECT_NE(resumed.status().message().find(policy + ": CRC-32"), std::string::npos)
      << resumed.status().message();
  // A truncated state.pt: its size differs.
  FlipByte(policy, fs::file_size(policy) / 2);  // back as it was
  const std::string state = run + "/state/state.pt";
  fs::resize_file(state, fs::file_size(state) - 10);
  resumed = run::Train(SmallRun(run, 1, /*resume=*/true));
  ASSERT_FALSE(resumed.ok());
  EXPECT_NE(resumed.status().message().find(state + ": "), std::string::npos)
      << resumed.status().message();
  EXPECT_NE(resumed.status().message().find("truncated"), std::string::npos);
  fs::remove_all(fs::path(run).parent_path());
}

TEST_F(Checkpoint, OlderManifestWithoutChecksumsResumesAndCorruptFilesAreStatuses) {
  const std::string run = TempDir("legacy") + "/run";
  ASSERT_TRUE(run::Train(SmallRun(run, 1)).ok());
  proto::CheckpointManifest m = Manifest(run);
  m.clear_files();
  m.set_format_version(1);
  std::string text;
  ASSERT_TRUE(google::protobuf::TextFormat::PrintToString(m, &text));
  ASSERT_TRUE(WriteFileAtomically(run + "/state/manifest.pbtxt", text).ok());
  // A format-1 checkpoint (no checksums) resumes, with a warning.
  auto resumed = run::Train(SmallRun(run, 1, /*resume=*/true));
  ASSERT_TRUE(resumed.ok()) << resumed.status().ToString();
  EXPECT_EQ(resumed->iterations, 2);
  EXPECT_EQ(Manifest(run).format_version(), 2);  // its next checkpoint has them

  // Unchecked files still fail as Statuses naming the file, never as exceptions: garbage in
  // state.pt, and a policy of another size (LibTorch would take any shape).
  auto spec = *core::MakeEnvSpec("pp_easy");
  auto config = SmallRun(run, 1).config;
  auto learner = *learner::Learner::Create(config, spec, nullptr);
  const std::string copy = fs::path(run).parent_path().string() + "/copy";
  fs::copy(run + "/state", copy);
  std::ofstream(copy + "/state.pt", std::ios::binary | std::ios::trunc) << "not an archive";
  Status st = learner->Load(copy);
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.message().find(copy + "/state.pt: cannot load"), std::string::npos) << st.message();
  EXPECT_EQ(st.message().find('\n'), std::string::npos) << "no backtrace: " << st.message();
  config.model.hidden *= 2;
  auto wider = *learner::Learner::Create(config, spec, nullptr);
  st = wider->Load(run + "/state");
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.message().find(run + "/state/policy.pt: "), std::string::npos) << st.message();
  EXPECT_NE(st.message().find("the model's is"), std::string::npos) << st.message();
  fs::remove_all(fs::path(run).parent_path());
}

// A tmpfs of its own, unmounted at the end (needs root; skipped otherwise).
class FullDisk : public Checkpoint {
 protected:
  void SetUp() override {
    Checkpoint::SetUp();
    dir_ = TempDir("disk");
    if (geteuid() != 0) GTEST_SKIP() << "mounting a small tmpfs needs root";
    if (mount("tmpfs", dir_.c_str(), "tmpfs", 0, "size=16m") != 0) {
      GTEST_SKIP() << "cannot mount a tmpfs on " << dir_ << ": " << std::strerror(errno);
    }
    mounted_ = true;
  }
  void TearDown() override {
    if (mounted_) umount2(dir_.c_str(), MNT_DETACH);
    fs::remove_all(dir_);
  }
  // Fills the file system with `path`, then frees `leave` bytes of it.
  static void Fill(const std::string& path, off_t leave) {
    const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ASSERT_GE(fd, 0);
    const std::string block(1 << 16, 'x');
    off_t size = 0;
    for (ssize_t n; (n = ::write(fd, block.data(), block.size())) > 0;) size += n;
    ASSERT_EQ(errno, ENOSPC);
    ASSERT_EQ(::ftruncate(fd, std::max<off_t>(0, size - leave)), 0);
    ::close(fd);
  }
  std::string dir_;
  bool mounted_ = false;
};

TEST_F(FullDisk, CheckpointFailsWithTheCauseAndThePreviousStateResumes) {
  const std::string run = dir_ + "/run";
  ASSERT_TRUE(run::Train(SmallRun(run, 1)).ok());
  ASSERT_EQ(Manifest(run).iteration(), 1);
  uintmax_t state_bytes = 0;
  for (const auto& e : fs::directory_iterator(run + "/state")) state_bytes += e.file_size();
  // Room for config.pbtxt and metrics.csv, not for a second copy of the state.
  const off_t leave = 64 << 10;
  ASSERT_GT(state_bytes, static_cast<uintmax_t>(2 * leave)) << "the test needs a larger state";
  Fill(dir_ + "/filler", leave);

  auto failed = run::Train(SmallRun(run, 1, /*resume=*/true));
  ASSERT_FALSE(failed.ok());
  const std::string& why = failed.status().message();
  EXPECT_NE(why.find("No space left on device"), std::string::npos) << why;
  EXPECT_NE(why.find(run + "/state.tmp/"), std::string::npos) << "names the file: " << why;
  EXPECT_EQ(why.find('\n'), std::string::npos) << "one line: " << why;
  EXPECT_FALSE(fs::exists(run + "/state.tmp")) << "the unfinished checkpoint is removed";
  EXPECT_EQ(Manifest(run).iteration(), 1) << "state/ is the previous checkpoint";

  // With space again the run resumes from that checkpoint (its files pass their CRC-32s).
  fs::remove(dir_ + "/filler");
  auto resumed = run::Train(SmallRun(run, 1, /*resume=*/true));
  ASSERT_TRUE(resumed.ok()) << resumed.status().ToString();
  EXPECT_EQ(resumed->iterations, 2);
  EXPECT_EQ(Manifest(run).iteration(), 2);
}

// A stale state.tmp (a crash while writing, or a full disk before this fix) is ignored and
// removed on resume.
TEST_F(Checkpoint, StaleStagingDirectoryIsRemovedOnResume) {
  const std::string run = TempDir("stale") + "/run";
  ASSERT_TRUE(run::Train(SmallRun(run, 1)).ok());
  fs::create_directories(run + "/state.tmp");
  std::ofstream(run + "/state.tmp/policy.pt") << "half";
  auto resumed = run::Train(SmallRun(run, 1, /*resume=*/true));
  ASSERT_TRUE(resumed.ok()) << resumed.status().ToString();
  EXPECT_EQ(resumed->iterations, 2);
  EXPECT_FALSE(fs::exists(run + "/state.tmp"));
  fs::remove_all(fs::path(run).parent_path());
}

}  // namespace
}  // namespace mixture
