#include "learner/run_start.h"

#include <filesystem>

#include "common/file_util.h"
#include "common/logging.h"
#include "common/text_proto.h"
#include "learner/checkpoint.h"

namespace mixture::learner {

StatusOr<RunStart> OpenRunDirectory(const std::string& dir, bool resume,
                                    const core::TrainerConfig& fresh, int update_threads) {
  RunStart start;
  const std::string state = dir + "/state";
  std::error_code ec;
  if (resume) {
    if (!std::filesystem::is_directory(dir, ec)) return NotFoundError(dir + ": no such run directory");
    RecoverDirectory(state);
    // A checkpoint that failed half-way (a full disk, a crash): state/ is the last complete one.
    if (std::filesystem::exists(dir + "/state.tmp", ec)) {
      LOG_WARN("{}/state.tmp: an unfinished checkpoint, removed (resuming from {})", dir, state);
      RETURN_IF_ERROR(RemoveTree(dir + "/state.tmp"));
    }
    RETURN_IF_ERROR(LoadTextProto(state + "/manifest.pbtxt", &start.manifest));
    ASSIGN_OR_RETURN(start.config,
                     core::CheckpointTrainerConfig(start.manifest.config(), state + "/manifest.pbtxt"));
  } else {
    if (std::filesystem::exists(state, ec)) {
      return FailedPreconditionError(dir + " already holds a run (use --resume, or another --out)");
    }
    start.config = fresh;
  }
  if (update_threads > 0) start.config.update_threads = update_threads;
  RETURN_IF_ERROR(core::ValidateTrainerConfig(start.config));
  RETURN_IF_ERROR(MakeDirs(dir));
  return start;
}

}  // namespace mixture::learner
