#include "learner/run_start.h"

#include <filesystem>

#include "common/file_util.h"
#include "common/text_proto.h"

namespace mixture::learner {

StatusOr<RunStart> OpenRunDirectory(const std::string& dir, bool resume,
                                    const core::TrainerConfig& fresh, int update_threads) {
  RunStart start;
  const std::string state = dir + "/state";
  if (resume) {
    if (!std::filesystem::is_directory(dir)) return NotFoundError(dir + ": no such run directory");
    RecoverDirectory(state);
    RETURN_IF_ERROR(LoadTextProto(state + "/manifest.pbtxt", &start.manifest));
    ASSIGN_OR_RETURN(start.config,
                     core::CheckpointTrainerConfig(start.manifest.config(), state + "/manifest.pbtxt"));
  } else {
    if (std::filesystem::exists(state)) {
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
