// Study protocols (common/proto/study.proto): loading with every field checked, and each
// participant's order of the condition x level cells.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "common/status.h"
#include "study.pb.h"
#include "study/participant.h"

namespace mixture::study {

// Upper bounds of a protocol (docs/user-study.md).
inline constexpr int kMaxLevels = 8;
inline constexpr int kMaxPracticeRounds = 20;
inline constexpr int kMaxRoundsPerCell = 20;
inline constexpr int kMaxDemographics = 20;
inline constexpr size_t kMaxFreeText = 200;

// Reads and checks a protocol; errors are "FILE: FIELD: what is wrong".
StatusOr<proto::StudyProtocol> LoadProtocol(const std::string& path);
Status ValidateProtocol(const proto::StudyProtocol& p, const std::string& file);

// The cells participant `id` plays, in order: every condition's levels together (the
// questionnaires follow each condition). "counterbalanced": the conditions' order is drawn from
// the id (one of the two orders, each with probability 1/2), the levels' order within every
// condition too; "fixed": the protocol's order.
std::vector<StudyCell> ParticipantOrder(const proto::StudyProtocol& p, const std::string& id);

// The env seed base of round `round` of `level` for participant `id`: the same in both
// conditions, so that the paired comparison plays the same maps. Practice rounds get their own.
uint64_t RoundSeed(const proto::StudyProtocol& p, const std::string& id, const std::string& level,
                   int round, bool practice);

}  // namespace mixture::study
