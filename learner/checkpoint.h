// The resume state of a run, RUN_DIR/state: how every trainer writes and reads it (the
// in-process loop and the learner role). The learner's files plus manifest.pbtxt, which records
// each file's size and CRC-32 (format_version 2); written into RUN_DIR/state.tmp and swapped in
// whole, so a failed save (a full disk) leaves the previous state/ as it was.
#pragma once

#include <string>

#include "checkpoint.pb.h"
#include "common/status.h"
#include "learner/learner.h"

namespace mixture::learner {

// Stages RUN_DIR/state.tmp (the learner's files, then `manifest` with their sizes and CRC-32s)
// and replaces RUN_DIR/state with it. On an error state/ is unchanged, state.tmp is removed and
// the Status names the file and the cause ("cannot write RUN_DIR/state.tmp/policy.pt...: write
// failed: No space left on device").
Status SaveCheckpoint(const Learner& learner, proto::CheckpointManifest manifest,
                      const std::string& run_dir);

// Loads RUN_DIR/state into `learner`, every file first checked against manifest.files (a
// changed file: DataLoss naming it). A manifest without files (written before format 2) loads
// unchecked, with a warning.
Status LoadCheckpoint(Learner& learner, const proto::CheckpointManifest& manifest,
                      const std::string& run_dir);

// Removes `path` and everything below it (an error names the path).
Status RemoveTree(const std::string& path);

}  // namespace mixture::learner
