// How every trainer opens its run directory (the in-process loop, the distributed orchestrator
// and the learner role): one resume path. A fresh start refuses a directory that already holds
// a state; --resume refuses a missing directory, finishes an interrupted checkpoint swap
// (RecoverDirectory), removes an unfinished dir/state.tmp (a checkpoint that failed half-way)
// and takes the config recorded in dir/state/manifest.pbtxt, validated.
#pragma once

#include <string>

#include "checkpoint.pb.h"
#include "common/status.h"
#include "core/trainer_config.h"

namespace mixture::learner {

struct RunStart {
  core::TrainerConfig config;           // the fresh config, or the checkpoint's
  proto::CheckpointManifest manifest;   // of dir/state (resume only)
};

// `update_threads` > 0 overrides the config's (also on resume: a machine property, not the
// run's). The returned config has passed ValidateTrainerConfig; dir exists afterwards.
StatusOr<RunStart> OpenRunDirectory(const std::string& dir, bool resume,
                                    const core::TrainerConfig& fresh, int update_threads = 0);

}  // namespace mixture::learner
