// Writes the seed corpora of the fuzz targets into OUT/<target>/ (deploy/fuzz.sh runs it once
// per build): small valid inputs made by the project's own writers, so that no binary seed is
// committed — a demo file (heuristic episodes of pp_easy and sfc_easy), weights files, a manifest
// of a reference config with one state file, the train / study / demos configs of configs/, and a
// few byte strings for the DDS messages, and (built with LibTorch) every state file of a
// checkpoint of state_file_fuzz's models. The HTTP targets' request scripts are text files in
// tests/fuzz/seeds/. Usage: fuzz_seeds OUT
#include <cstdio>
#include <string>
#include <vector>

#include <google/protobuf/text_format.h>

#include "checkpoint.pb.h"
#include "common/file_util.h"
#include "common/rng.h"
#include "core/env_spec.h"
#include "core/trainer_config.h"
#include "envs/demos/demo_gen.h"
#include "envs/demos/demo_io.h"
#include "model/weights_file.h"
#ifdef MIXTURE_FUZZ_STATE_FILES
#include <filesystem>

#include "tests/fuzz/state_file_models.h"
#endif

namespace mixture {
namespace {

Status Write(const std::string& dir, const std::string& name, const std::string& data) {
  RETURN_IF_ERROR(MakeDirs(dir));
  return WriteFileAtomically(dir + "/" + name, data);
}

Status DemoSeeds(const std::string& out) {
  for (const char* preset : {"pp_easy", "sfc_easy"}) {
    ASSIGN_OR_RETURN(auto spec, core::MakeEnvSpec(preset));
    ASSIGN_OR_RETURN(auto episodes, envs::GenerateDemos(spec, 8, 1));
    episodes.resize(1);
    const std::string path = out + "/demo_file_fuzz/" + preset + ".demo";
    RETURN_IF_ERROR(MakeDirs(out + "/demo_file_fuzz"));
    RETURN_IF_ERROR(envs::WriteDemoFile(
        path, envs::MakeDemoHeader(*spec, proto::DEMO_SOURCE_HEURISTIC, "fuzz_seeds", 1), episodes));
  }
  return Status::Ok();
}

Status WeightsSeeds(const std::string& out) {
  RETURN_IF_ERROR(MakeDirs(out + "/weights_file_fuzz"));
  for (int n : {0, 1, 16}) {
    core::FlatWeights w;
    w.layout_hash = 0x1234abcdull + n;
    for (int k = 0; k < n; ++k) w.values.push_back(0.25f * k - 1);
    RETURN_IF_ERROR(model::WriteWeightsFile(out + "/weights_file_fuzz/" + std::to_string(n) + ".weights", w));
  }
  return Status::Ok();
}

Status ManifestSeeds(const std::string& out) {
  ASSIGN_OR_RETURN(core::TrainerConfig config, core::ReferenceTrainerConfig("pp_easy", core::Method::kMixture));
  proto::CheckpointManifest m;
  m.set_format_version(2);
  core::ToProto(config, m.mutable_config());
  m.set_iteration(3);
  m.set_policy_version(3);
  const std::string file = "state bytes";
  proto::StateFile* f = m.add_files();
  f->set_name("policy.pt");
  f->set_size(file.size());
  f->set_crc32(Crc32(file.data(), file.size()));
  std::string text;
  google::protobuf::TextFormat::PrintToString(m, &text);
  RETURN_IF_ERROR(Write(out + "/manifest_fuzz", "manifest.txt", text + std::string(1, '\0') + file));
  std::string train;
  google::protobuf::TextFormat::PrintToString(m.config(), &train);
  return Write(out + "/config_fuzz", "train_reference.txt", std::string(1, '\0') + train);
}

Status ConfigSeeds(const std::string& out, const std::string& source) {
  const std::vector<std::pair<char, std::string>> files = {
      {0, "configs/train_pp_easy_quick.pbtxt"}, {0, "configs/human_mixture.pbtxt"},
      {1, "configs/study_test.pbtxt"}, {1, "configs/study_fc.pbtxt"},
      {2, "configs/demos_fc_medium.pbtxt"}};
  for (const auto& [kind, rel] : files) {
    ASSIGN_OR_RETURN(const std::string text, ReadFile(source + "/" + rel));
    const std::string name = rel.substr(rel.rfind('/') + 1);
    RETURN_IF_ERROR(Write(out + "/config_fuzz", name, std::string(1, kind) + text));
  }
  return Status::Ok();
}

Status DdsSeeds(const std::string& out) {
  Rng rng(7);
  for (int k = 0; k < 8; ++k) {
    std::string bytes;
    for (int b = 0; b < 256 * (k + 1); ++b) bytes.push_back(static_cast<char>(rng.NextU64()));
    RETURN_IF_ERROR(Write(out + "/dds_messages_fuzz", "random" + std::to_string(k), bytes));
  }
  return Write(out + "/dds_messages_fuzz", "origin", std::string("\x00\x04", 2) + "12:345");
}

#ifdef MIXTURE_FUZZ_STATE_FILES
// Each file of a checkpoint written by the learner's writers, behind state_file_fuzz's first byte
// (the file's index in kStateFileNames).
Status StateFileSeeds(const std::string& out) {
  const std::string raw = out + "/state_file_fuzz.raw";
  auto models = fuzz::MakeStateFileModels();
  RETURN_IF_ERROR(fuzz::WriteStateFileSeeds(*models, raw));
  for (int i = 0; i < fuzz::kNumStateFiles; ++i) {
    ASSIGN_OR_RETURN(const std::string bytes, ReadFile(raw + "/" + fuzz::kStateFileNames[i]));
    RETURN_IF_ERROR(Write(out + "/state_file_fuzz", fuzz::kStateFileNames[i],
                          std::string(1, static_cast<char>(i)) + bytes));
  }
  std::filesystem::remove_all(raw);
  return Status::Ok();
}
#endif

}  // namespace
}  // namespace mixture

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: fuzz_seeds OUT\n");
    return 2;
  }
  const std::string out = argv[1];
  for (const mixture::Status& st :
       {mixture::DemoSeeds(out), mixture::WeightsSeeds(out), mixture::ManifestSeeds(out),
        mixture::ConfigSeeds(out, MIXTURE_SOURCE_DIR), mixture::DdsSeeds(out),
#ifdef MIXTURE_FUZZ_STATE_FILES
        mixture::StateFileSeeds(out),
#endif
       }) {
    if (!st.ok()) {
      std::fprintf(stderr, "fuzz_seeds: %s\n", st.message().c_str());
      return 1;
    }
  }
  return 0;
}
