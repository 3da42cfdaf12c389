// participant.json of a user study directory (docs/user-study.md): parsing with every field
// checked, so that `study report` computes nothing from a malformed or tampered file. Errors are
// one line, "FILE: FIELD: what is wrong" (e.g. "p07/participant.json: rounds[2].score: expected
// a number, got string"). Keys the contract does not name are ignored (forward compatible).
#pragma once

#include <array>
#include <cmath>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "common/status.h"
#include "study/stats.h"

namespace mixture::study {

inline constexpr char kNoComm[] = "noComm";
inline constexpr char kWithComm[] = "withComm";

// 1 to 32 characters of [A-Za-z0-9_-]: participant ids and level names (both name files).
bool IsValidName(const std::string& s);
bool IsValidCondition(const std::string& s);

struct StudyCell {
  std::string condition;
  std::string level;
};

// One played round (a row of "rounds").
struct StudyRound {
  std::string condition;
  std::string level;
  int round = 0;
  bool practice = false;
  std::string file;  // <condition>_<level>_r<round>.demo (practice: _p<round>), in the folder
  bool won = false;
  int steps = 0;
  double score = 0;
  int fires_found = 0;
  int fires_extinguished = 0;  // "tasks completed"
  double seconds_per_step = 0;  // mean step seconds (wall clock, away time excluded)
  // Issue 32 §1, from the round's choice times (NaN for rounds recorded before them): the mean
  // over steps of the time from the step's start to the last robot's choice (steps where some
  // robot chose), and the share of robot-steps left without a choice (tick mode: they stayed).
  double decision_seconds = std::nan("");
  double unchosen_share = std::nan("");
  double away_seconds = 0;  // time the page was away during the round (excluded from all)
};

// The post-condition questionnaires of one condition: NASA-TLX first, then SUS. Between the
// two forms "sus" is absent, null or ten zeros (as study serve saves an unanswered form).
struct Questionnaire {
  std::array<double, kTlxSubscales> tlx{};  // kTlxSubscaleNames order, 0-100 in steps of 5
  std::array<int, kSusItems> sus{};         // 1-5 each when has_sus
  double tlx_score = 0;                     // RawTlx
  double sus_score = 0;                     // SusScore
  bool has_sus = false;                     // set by ParseParticipant
};

struct Participant {
  std::string id;
  std::vector<StudyCell> order;
  std::vector<std::pair<std::string, std::string>> demographics;  // numbers as text
  std::vector<StudyRound> rounds;
  std::map<std::string, Questionnaire> questionnaires;  // by condition; absent until filled in
  bool done = false;
};

// Parses the text of one participant.json; `file` names it in errors.
StatusOr<Participant> ParseParticipant(const std::string& text, const std::string& file);

// Reads STUDY/participants/*/participant.json, sorted by id. Each id must equal its folder's
// name. A folder without participant.json is skipped: study serve creates the folder just
// before it writes the file.
StatusOr<std::vector<Participant>> LoadParticipants(const std::string& study_dir);

}  // namespace mixture::study
