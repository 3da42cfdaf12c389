// Participant codes (docs/user-study.md, "Participant codes"): before the study the experimenter
// issues one code per participant (`mixture study codes --dir STUDY --count N`), prints the sheet
// and hands each participant a slip; a participant joins — and rejoins after a closed tab — with
// that code, never with a bare id, so nobody can take over another's session by naming it and no
// stranger can create participants. STUDY/codes.tsv holds "id<TAB>code" lines (mode 0600),
// STUDY/codes-sheet.txt the printable sheet; both are rewritten atomically.
#pragma once

#include <string>
#include <vector>

#include "common/status.h"

namespace mixture::study {

struct ParticipantCode {
  std::string id;    // p001, p002, ... (continuing the study's existing codes)
  std::string code;  // "xxxx-xxxx": 8 of 31 unambiguous letters and digits (~40 bits)
};

inline constexpr int kMaxCodesPerCall = 1000;

// STUDY/codes.tsv's codes (NotFound when the study has none yet; DataLoss naming the line when
// the file is malformed).
StatusOr<std::vector<ParticipantCode>> ReadCodes(const std::string& study_dir);

// Appends `count` (1..kMaxCodesPerCall) new codes to STUDY (created if needed) and rewrites the
// sheet; returns the new ones. `url` (may be empty) is printed on the sheet.
StatusOr<std::vector<ParticipantCode>> IssueCodes(const std::string& study_dir, int count,
                                                  const std::string& url);

// A code as typed ("ABCD EFGH", "abcd-efgh ") in its canonical form "abcd-efgh"; "" when it
// cannot be one.
std::string CanonicalCode(const std::string& typed);

}  // namespace mixture::study
