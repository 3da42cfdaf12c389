// Fuzzes the study's and the runs' own files as `study report`, `study serve`, `mixture results`
// and `train` read them (issue 30 §5). The first byte picks the file; the rest is its content:
// 0 participant.json (study/participant.h ParseParticipant), 1 a ratings file (ParseRatings),
// 2 codes.tsv (study/codes.h ReadCodes), 3 metrics.csv (learner/metrics_csv.h: the resume
// reader and the last row train's summary is made from), 4 a run directory's summary.json and
// metrics.csv for `mixture results` (study/results.h LoadRunDirectory; the two parts split at
// the first NUL byte). Every refusal must be a Status, never a crash.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>

#include "common/file_util.h"
#include "learner/metrics_csv.h"
#include "study/codes.h"
#include "study/participant.h"
#include "study/results.h"
#include "study/training_sets.h"
#include "tests/fuzz/http_requests.h"

namespace {

void WriteOrTrap(const std::string& path, const std::string& text) {
  if (!mixture::WriteFileAtomically(path, text).ok()) __builtin_trap();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* bytes, size_t size) {
  if (size == 0) return 0;
  static const std::string dir = mixture::fuzz::ScratchDir("study_files");
  const std::string text(reinterpret_cast<const char*>(bytes) + 1, size - 1);
  switch (bytes[0] % 5) {
    case 0: (void)mixture::study::ParseParticipant(text, "fuzz/participant.json"); break;
    case 1: (void)mixture::study::ParseRatings(text, "fuzz/ratings.json"); break;
    case 2:
      WriteOrTrap(dir + "/codes.tsv", text);
      (void)mixture::study::ReadCodes(dir);
      break;
    case 3:
      WriteOrTrap(dir + "/metrics.csv", text);
      (void)mixture::learner::MetricsCsvRowsUpTo(dir + "/metrics.csv", 1000000);
      (void)mixture::learner::LastMetricsCsvRow(dir + "/metrics.csv");
      break;
    default: {
      const std::string run = dir + "/run";
      std::filesystem::create_directories(run);
      const size_t nul = text.find('\0');
      WriteOrTrap(run + "/summary.json", text.substr(0, nul));
      WriteOrTrap(run + "/metrics.csv", nul == std::string::npos ? "" : text.substr(nul + 1));
      (void)mixture::study::LoadRunDirectory(run);
    }
  }
  return 0;
}
