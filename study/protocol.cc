#include "study/protocol.h"

#include <algorithm>
#include <cmath>
#include <set>

#include "common/file_util.h"
#include "common/rng.h"
#include "common/text_proto.h"
#include "core/env_spec.h"

namespace mixture::study {
namespace {

Status FieldError(const std::string& file, const std::string& field, const std::string& what) {
  return InvalidArgumentError(file + ": " + field + ": " + what);
}

std::string Indexed(const char* name, int i) { return std::string(name) + "[" + std::to_string(i) + "]"; }

Status CheckLevels(const proto::StudyProtocol& p, const std::string& file) {
  if (p.levels_size() < 1 || p.levels_size() > kMaxLevels) {
    return FieldError(file, "levels", "1 to " + std::to_string(kMaxLevels) + " levels, got " +
                                          std::to_string(p.levels_size()));
  }
  std::set<std::string> names;
  for (int i = 0; i < p.levels_size(); ++i) {
    const proto::StudyLevel& l = p.levels(i);
    const std::string f = Indexed("levels", i);
    if (!IsValidName(l.name())) return FieldError(file, f + ".name", "1-32 of [A-Za-z0-9_-]");
    if (!names.insert(l.name()).second) return FieldError(file, f + ".name", "repeats '" + l.name() + "'");
    auto spec = core::MakeEnvSpec(l.preset(), {l.n_fires(), l.max_steps()});
    if (!spec.ok()) return FieldError(file, f + ".preset", spec.status().message());
  }
  if (!p.practice_level().empty() && !names.count(p.practice_level())) {
    return FieldError(file, "practice_level", "'" + p.practice_level() + "' is not a level");
  }
  return Status::Ok();
}

Status CheckConditions(const proto::StudyProtocol& p, const std::string& file) {
  if (p.conditions_size() < 1 || p.conditions_size() > 2) {
    return FieldError(file, "conditions", "1 or 2 conditions (noComm, withComm)");
  }
  std::set<std::string> names;
  for (int i = 0; i < p.conditions_size(); ++i) {
    const proto::StudyCondition& c = p.conditions(i);
    const std::string f = Indexed("conditions", i);
    if (!IsValidCondition(c.name())) return FieldError(file, f + ".name", "noComm or withComm");
    if (!names.insert(c.name()).second) return FieldError(file, f + ".name", "repeats " + c.name());
    if (c.with_comm() != (c.name() == kWithComm)) {
      return FieldError(file, f + ".with_comm", "must be " +
                                                    std::string(c.name() == kWithComm ? "true" : "false") +
                                                    " for " + c.name());
    }
  }
  return Status::Ok();
}

Status CheckDemographics(const proto::StudyProtocol& p, const std::string& file) {
  if (p.demographics_size() > kMaxDemographics) {
    return FieldError(file, "demographics", "at most " + std::to_string(kMaxDemographics) + " fields");
  }
  std::set<std::string> names;
  for (int i = 0; i < p.demographics_size(); ++i) {
    const proto::DemographicField& d = p.demographics(i);
    const std::string f = Indexed("demographics", i);
    const bool ok = !d.name().empty() && d.name().size() <= 32 &&
                    std::all_of(d.name().begin(), d.name().end(), [](char ch) {
                      return std::isalnum(static_cast<unsigned char>(ch)) || ch == '_';
                    });
    if (!ok) return FieldError(file, f + ".name", "1-32 of [A-Za-z0-9_]");
    if (!names.insert(d.name()).second) return FieldError(file, f + ".name", "repeats " + d.name());
    if (d.label().empty() || d.label().size() > 500) return FieldError(file, f + ".label", "1-500 characters");
    if (d.choices_size() > 20) return FieldError(file, f + ".choices", "at most 20");
    for (const std::string& c : d.choices()) {
      if (c.empty() || c.size() > 64) return FieldError(file, f + ".choices", "1-64 characters each");
    }
  }
  return Status::Ok();
}

}  // namespace

Status ValidateProtocol(const proto::StudyProtocol& p, const std::string& file) {
  RETURN_IF_ERROR(CheckLevels(p, file));
  RETURN_IF_ERROR(CheckConditions(p, file));
  RETURN_IF_ERROR(CheckDemographics(p, file));
  if (!std::isfinite(p.tick_seconds()) || p.tick_seconds() < 0 || p.tick_seconds() > 600 ||
      (p.tick_seconds() > 0 && p.tick_seconds() < 0.05)) {
    return FieldError(file, "tick_seconds", "0 (step on input) or in [0.05, 600]");
  }
  if (p.practice_rounds() < 0 || p.practice_rounds() > kMaxPracticeRounds) {
    return FieldError(file, "practice_rounds", "in [0, " + std::to_string(kMaxPracticeRounds) + "]");
  }
  if (p.rounds_per_cell() < 1 || p.rounds_per_cell() > kMaxRoundsPerCell) {
    return FieldError(file, "rounds_per_cell", "in [1, " + std::to_string(kMaxRoundsPerCell) + "]");
  }
  if (p.order() != "counterbalanced" && p.order() != "fixed") {
    return FieldError(file, "order", "counterbalanced or fixed, got '" + p.order() + "'");
  }
  if (p.welcome().size() > 4000) return FieldError(file, "welcome", "at most 4000 characters");
  for (int i = 0; i < p.conditions_size(); ++i) {
    if (p.conditions(i).instructions().size() > 4000) {
      return FieldError(file, Indexed("conditions", i) + ".instructions", "at most 4000 characters");
    }
  }
  return Status::Ok();
}

StatusOr<proto::StudyProtocol> LoadProtocol(const std::string& path) {
  proto::StudyProtocol p;
  RETURN_IF_ERROR(LoadTextProto(path, &p));
  RETURN_IF_ERROR(ValidateProtocol(p, path));
  return p;
}

namespace {

uint64_t IdSeed(const proto::StudyProtocol& p, const std::string& id) {
  return Rng::DeriveSeed(p.seed(), Crc32(id.data(), id.size()));
}

}  // namespace

std::vector<StudyCell> ParticipantOrder(const proto::StudyProtocol& p, const std::string& id) {
  std::vector<int> conditions(p.conditions_size());
  for (int i = 0; i < p.conditions_size(); ++i) conditions[i] = i;
  Rng rng(IdSeed(p, id));
  const bool shuffle = p.order() == "counterbalanced";
  if (shuffle && conditions.size() == 2 && rng.Uniform() < 0.5) std::swap(conditions[0], conditions[1]);
  std::vector<StudyCell> order;
  for (int c : conditions) {
    std::vector<int> levels(p.levels_size());
    for (int i = 0; i < p.levels_size(); ++i) levels[i] = i;
    if (shuffle) {
      for (int i = p.levels_size() - 1; i > 0; --i) std::swap(levels[i], levels[rng.UniformInt(i + 1)]);
    }
    for (int l : levels) order.push_back({p.conditions(c).name(), p.levels(l).name()});
  }
  return order;
}

uint64_t RoundSeed(const proto::StudyProtocol& p, const std::string& id, const std::string& level,
                   int round, bool practice) {
  const uint64_t by_level = Rng::DeriveSeed(IdSeed(p, id), Crc32(level.data(), level.size()));
  return Rng::DeriveSeed(by_level, static_cast<uint64_t>(round) + (practice ? 1000 : 0));
}

}  // namespace mixture::study
