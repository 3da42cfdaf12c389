// The state of one joined participant of a StudySite (private to study/serve*.cc).
#pragma once

#include <chrono>
#include <memory>
#include <string>

#include "study/participant.h"
#include "study/serve.h"
#include "ui/record_session.h"

namespace mixture::study {

struct StudySite::Live {
  study::Participant p;  // what participant.json holds for `study report`
  // Where the participant is: demographics | instructions | practice | round | tlx | sus | done.
  std::string stage;
  int block = 0;        // condition block: cells [block * levels, (block + 1) * levels) of p.order
  int level_index = 0;  // cell within the block
  int round = 0;        // round within the cell
  int practice_played = 0;
  std::string token;    // the joined tab's; empty until a tab joins
  std::chrono::steady_clock::time_point last_seen;
  // The round being played (created on first use) and the last one that ended (still shown).
  std::shared_ptr<ui::RecordSession> session, finished;
  std::string session_key, finished_key;
};

}  // namespace mixture::study
