#include "learner/checkpoint.h"

#include <google/protobuf/text_format.h>

#include <filesystem>
#include <system_error>
#include <vector>

#include "common/file_util.h"
#include "common/logging.h"

namespace mixture::learner {

Status RemoveTree(const std::string& path) {
  std::error_code ec;
  std::filesystem::remove_all(path, ec);
  if (ec) return InternalError(path + ": cannot remove: " + ec.message());
  return Status::Ok();
}

Status SaveCheckpoint(const Learner& learner, proto::CheckpointManifest manifest,
                      const std::string& run_dir) {
  const std::string staged = run_dir + "/state.tmp";
  RETURN_IF_ERROR(RemoveTree(staged));
  std::vector<StateFile> files;
  BatchedSync batch(staged);  // one syncfs for the whole checkpoint, before it is installed
  Status st = learner.Save(staged, &files);
  if (st.ok()) {
    manifest.set_format_version(2);
    manifest.clear_files();
    for (const StateFile& f : files) {
      proto::StateFile* entry = manifest.add_files();
      entry->set_name(f.name);
      entry->set_size(f.size);
      entry->set_crc32(f.crc32);
    }
    std::string text;
    google::protobuf::TextFormat::PrintToString(manifest, &text);
    st = WriteFileAtomically(staged + "/manifest.pbtxt", text);
  }
  if (st.ok()) st = batch.Commit();
  if (st.ok()) st = ReplaceDirectory(staged, run_dir + "/state");
  if (!st.ok()) {
    (void)RemoveTree(staged);  // best effort: a resume ignores state.tmp anyway
    return Status(st.code(),
                  "checkpoint not written (" + run_dir + "/state unchanged): " + st.message());
  }
  return Status::Ok();
}

Status LoadCheckpoint(Learner& learner, const proto::CheckpointManifest& manifest,
                      const std::string& run_dir) {
  const std::string dir = run_dir + "/state";
  std::vector<StateFile> expected;
  for (const proto::StateFile& f : manifest.files()) {
    expected.push_back(StateFile{f.name(), f.size(), f.crc32()});
  }
  if (expected.empty()) {
    LOG_WARN(
        "{}/manifest.pbtxt records no file checksums (a checkpoint written before format 2): "
        "its files are loaded unchecked",
        dir);
  }
  return learner.Load(dir, &expected);
}

}  // namespace mixture::learner
