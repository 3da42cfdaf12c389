// The state files' read (learner/state_files.h ParseArchive): what a crafted archive with a
// matching manifest can and cannot make LibTorch do; every input of tests/fuzz/findings-libtorch/
// replayed.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <string>

#include "common/file_util.h"
#include "common/status.h"
#include "learner/state_files.h"
#include "tests/fuzz/state_file_models.h"

namespace mixture {
namespace {

std::string ArchiveBytes(const std::function<void(torch::serialize::OutputArchive&)>& fill) {
  std::string bytes;
  torch::serialize::OutputArchive ar;
  fill(ar);
  ar.save_to([&bytes](const void* data, size_t size) -> size_t {
    bytes.append(static_cast<const char*>(data), size);
    return size;
  });
  return bytes;
}

// A crafted state file (with a manifest rewritten to match it) that LibTorch 1.13 parses into a
// tensor reaching past the bytes behind it is refused before anything reads the tensor;
// state_file_fuzz found both kinds, a storage record swapped for a smaller one (ASan: a heap
// overflow in TensorValues) and a shape larger than the storage.
TEST(StateFiles, ATensorBeyondTheBytesOfItsFileIsRefused) {
  const std::string path = "RUN/state/state.pt";
  auto read_a = [](torch::serialize::InputArchive& ar) {
    torch::Tensor t;
    ar.read("a", t);
    return learner::TensorValues<double>(t, torch::kFloat64, "a").status();
  };
  const torch::Tensor a = torch::tensor({1.0, 2.0, 3.0}, torch::kFloat64);
  const torch::Tensor b = torch::tensor({4.0}, torch::kFloat64);
  const learner::ArchiveFill a_and_b = [&](torch::serialize::OutputArchive& ar) {
    ar.write("a", a);
    ar.write("b", b);
  };
  const std::string good = ArchiveBytes(a_and_b);
  ASSERT_TRUE(learner::ParseArchive(path, good, a_and_b, read_a).ok())
      << learner::ParseArchive(path, good, a_and_b, read_a).ToString();
  // a's storage element count 3 (a number of data.pkl, which may differ from ours) becomes 200:
  // one byte (LibTorch checks no zip CRC).
  std::string grown = good;
  const size_t count = grown.find("K\x03", grown.find("cpu", grown.find("DoubleStorage")));
  ASSERT_NE(count, std::string::npos);
  grown[count + 1] = static_cast<char>(200);
  Status st = learner::ParseArchive(path, grown, a_and_b, read_a);
  EXPECT_EQ(st.code(), StatusCode::kDataLoss) << st.ToString();
  EXPECT_EQ(st.message().rfind(path + ": cannot load: tensor a claims a storage of 1600 bytes, the file holds 24 bytes", 0),
            0u)
      << st.ToString();
  // a's storage key "0" (record data/0) becomes b's "1": a string of data.pkl, refused before
  // LibTorch's unpickler reads it (which would give tensor a the 8 bytes of b's record).
  std::string swapped = good;
  const size_t key = swapped.find(std::string("X\x01\x00\x00\x00" "0", 6), swapped.find("DoubleStorage"));
  ASSERT_NE(key, std::string::npos);
  swapped[key + 5] = '1';
  st = learner::ParseArchive(path, swapped, a_and_b, read_a);
  EXPECT_EQ(st.code(), StatusCode::kDataLoss) << st.ToString();
  EXPECT_NE(st.message().find("not the archive this program writes for this file: data.pkl differs from ours at its opcode"),
            std::string::npos)
      << st.ToString();
  torch::Tensor big = a.clone();
  big.unsafeGetTensorImpl()->set_sizes_contiguous({1000});  // 1000 elements over a storage of 3
  const learner::ArchiveFill just_a = [&](torch::serialize::OutputArchive& ar) { ar.write("a", a); };
  st = learner::ParseArchive(path, ArchiveBytes([&](torch::serialize::OutputArchive& ar) { ar.write("a", big); }),
                             just_a, read_a);
  EXPECT_EQ(st.code(), StatusCode::kDataLoss) << st.ToString();
  EXPECT_NE(st.message().find("tensor a ([1000] Double, storage offset 0) reaches past its storage of 3 elements"),
            std::string::npos)
      << st.ToString();
}

// The records LibTorch compiles or unpickles on load other than the values (code/: TorchScript
// source, its debug pickles; the version records) must be byte for byte what this build writes
// for the file: one byte of source changed as state_file_fuzz did (LibTorch 1.13's TorchScript
// type parser then dereferences a wild pointer: SIGSEGV), another key set, a record added or
// repeated in another case, are refused before LibTorch parses the archive; values and shapes
// may differ.
TEST(StateFiles, AnArchiveWhoseSourceIsNotOursIsRefusedBeforeLibTorchReadsIt) {
  const std::string path = "RUN/state/critic.pt";
  torch::nn::Linear ours(3, 2), other(3, 2);
  torch::nn::Linear wider(5, 4);
  const learner::ArchiveFill like = [&](torch::serialize::OutputArchive& ar) { ours->save(ar); };
  int loads = 0;
  auto load = [&](torch::serialize::InputArchive& ar) {
    ++loads;
    RETURN_IF_ERROR(learner::CheckModuleArchive(*ours, ar));
    ours->load(ar);
    return Status::Ok();
  };
  // Other values, same structure: loaded.
  other->weight.data().fill_(0.5f);
  const std::string good = ArchiveBytes([&](torch::serialize::OutputArchive& ar) { other->save(ar); });
  ASSERT_TRUE(learner::ParseArchive(path, good, like, load).ok()) << learner::ParseArchive(path, good, like, load).ToString();
  EXPECT_EQ(ours->weight[0][0].item<float>(), 0.5f);
  // Other shapes: code/ is the same (types only), CheckModuleArchive names the shape.
  Status st = learner::ParseArchive(path, ArchiveBytes([&](torch::serialize::OutputArchive& ar) { wider->save(ar); }),
                                    like, load);
  EXPECT_NE(st.message().find("weight is [4, 5] Float, the model's is [2, 3] Float"), std::string::npos) << st.ToString();
  loads = 0;
  // state_file_fuzz's crash: an attribute declaration `__buffers__ = []` turned into `: []`.
  std::string crafted = good;
  const size_t at = crafted.find("__buffers__ = ");
  ASSERT_NE(at, std::string::npos) << "no stored TorchScript source in the archive";
  crafted[at + 12] = ':';
  st = learner::ParseArchive(path, crafted, like, load);
  EXPECT_EQ(st.code(), StatusCode::kDataLoss);
  EXPECT_EQ(st.message().rfind(path + ": cannot load: not the archive this program writes for this file: record ", 0), 0u)
      << st.ToString();
  EXPECT_NE(st.message().find("/code/"), std::string::npos) << st.ToString();
  EXPECT_NE(st.message().find("differs from ours"), std::string::npos) << st.ToString();
  // Another key set (another module) is another source.
  st = learner::ParseArchive(path, ArchiveBytes([&](torch::serialize::OutputArchive& ar) {
                               ar.write("weight", other->weight);
                               ar.write("extra", other->bias);
                             }),
                             like, load);
  EXPECT_NE(st.message().find("not the archive this program writes for this file"), std::string::npos) << st.ToString();
  // A record renamed into another case (LibTorch finds records case-insensitively).
  std::string recased = good;
  const size_t version = recased.rfind("/version");
  ASSERT_NE(version, std::string::npos);
  recased.replace(version, 8, "/VERSION");
  st = learner::ParseArchive(path, recased, like, load);
  EXPECT_NE(st.message().find("/VERSION is not one of ours"), std::string::npos) << st.ToString();
  // The DOS directory attribute on the code/ entry's directory record (state_file_fuzz: miniz
  // then handed the TorchScript lexer bytes that were not the record's).
  std::string directory = good;
  const size_t central = directory.find(std::string("PK\x01\x02", 4));
  size_t code = central;
  while (code != std::string::npos && directory.compare(code + 46, 12, "archive/code") != 0) {
    code = directory.find(std::string("PK\x01\x02", 4), code + 4);
  }
  ASSERT_NE(code, std::string::npos);
  directory[code + 38] = 0x10;  // external attributes
  st = learner::ParseArchive(path, directory, like, load);
  EXPECT_NE(st.message().find("/code/"), std::string::npos) << st.ToString();
  EXPECT_NE(st.message().find("differs from ours"), std::string::npos) << st.ToString();
  // A zip64 directory end (which miniz goes by) pointing elsewhere than the 32-bit one.
  std::string z64 = good;
  const size_t z64_end = z64.rfind(std::string("PK\x06\x06", 4));
  ASSERT_NE(z64_end, std::string::npos);
  z64[z64_end + 48] = static_cast<char>(z64[z64_end + 48] + 1);  // central directory offset
  st = learner::ParseArchive(path, z64, like, load);
  EXPECT_NE(st.message().find("the zip64 directory end differs from the directory end"), std::string::npos)
      << st.ToString();
  // Saved straight to a path (as builds before 906dfe9 did): records under critic/, not archive/.
  const std::string saved = (std::filesystem::temp_directory_path() / "critic.pt").string();
  torch::save(other, saved);
  StatusOr<std::string> old_build = ReadFile(saved);
  ASSERT_TRUE(old_build.ok()) << old_build.status().ToString();
  std::remove(saved.c_str());
  st = learner::ParseArchive(path, *old_build, like, load);
  EXPECT_NE(st.message().find("its records lie under critic/, ours under archive/"), std::string::npos) << st.ToString();
  EXPECT_NE(st.message().find("resume such a run with the build that wrote it"), std::string::npos) << st.ToString();
  EXPECT_EQ(loads, 0) << "a refused archive reached the reader";
}

// The inputs of tests/fuzz/findings-libtorch/ (state_file_fuzz: SIGSEGV inside LibTorch's
// TorchScript parser, a leak in its zip reader) are refused with a Status naming the file.
TEST(StateFiles, TheFuzzersLibTorchFindingsAreRefused) {
  auto models = fuzz::MakeStateFileModels();
  int replayed = 0;
  for (const auto& entry : std::filesystem::directory_iterator(std::string(MIXTURE_SOURCE_DIR) +
                                                               "/tests/fuzz/findings-libtorch")) {
    if (entry.path().extension() == ".md") continue;
    const std::string bytes = ReadFile(entry.path().string()).value();
    ASSERT_FALSE(bytes.empty());
    const int file = static_cast<uint8_t>(bytes[0]) % fuzz::kNumStateFiles;
    const std::string path = std::string("RUN/state/") + fuzz::kStateFileNames[file];
    const Status st = learner::ParseArchive(
        path, bytes.substr(1),
        [&](torch::serialize::OutputArchive& ar) { fuzz::WriteStateFile(*models, file, ar); },
        [](torch::serialize::InputArchive&) { return Status::Ok(); });
    EXPECT_EQ(st.code(), StatusCode::kDataLoss) << entry.path() << ": " << st.ToString();
    EXPECT_EQ(st.message().rfind(path + ": cannot load: ", 0), 0u) << st.ToString();
    std::printf("%s: %s\n", entry.path().filename().c_str(), st.message().c_str());
    ++replayed;
  }
  EXPECT_EQ(replayed, 4);
}

}  // namespace
}  // namespace mixture
