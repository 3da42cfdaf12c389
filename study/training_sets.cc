#include "study/training_sets.h"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include <nlohmann/json.hpp>

#include "common/file_util.h"
#include "envs/demos/demo_io.h"

namespace mixture::study {
namespace {

// Participants kept by --min-rating (all when not given).
StatusOr<std::set<std::string>> RatedParticipants(const ReportOptions& o,
                                                  const std::vector<Participant>& ps) {
  std::set<std::string> keep;
  if (!o.min_rating) {
    for (const Participant& p : ps) keep.insert(p.id);
    return keep;
  }
  ASSIGN_OR_RETURN(std::string text, ReadFile(o.ratings_file));
  ASSIGN_OR_RETURN(const auto ratings, ParseRatings(text, o.ratings_file));
  for (const auto& [id, rating] : ratings) {
    if (rating >= *o.min_rating) keep.insert(id);
  }
  return keep;
}


// The first file's header (participant cleared) or, for later files, a check that they were
// recorded in the same setting; the merged cap is the largest.
Status MergeHeader(const proto::DemoHeader& h, const std::string& file, TrainingSet* set) {
  if (set->files == 0) {
    set->header = h;
    set->header.clear_participant();
    return Status::Ok();
  }
  const proto::DemoHeader& first = set->header;
  std::string classes_a, classes_b;
  for (const auto& c : first.classes()) classes_a += c.SerializeAsString();
  for (const auto& c : h.classes()) classes_b += c.SerializeAsString();
  if (h.preset() != first.preset() || h.with_comm() != first.with_comm() ||
      h.comm_size() != first.comm_size() || h.map_size() != first.map_size() ||
      h.vision() != first.vision() || h.n_fires() != first.n_fires() ||
      classes_a != classes_b) {
    return InvalidArgumentError(
        file + ": recorded with preset " + h.preset() + (h.with_comm() ? " with" : " without") +
        " comm (K = " + std::to_string(h.comm_size()) + ", " + std::to_string(h.n_fires()) +
        " fires), the training set " + set->path + " has preset " + first.preset() +
        (first.with_comm() ? " with" : " without") + " comm (K = " +
        std::to_string(first.comm_size()) + ", " + std::to_string(first.n_fires()) + " fires)");
  }
  set->header.set_max_steps(std::max(first.max_steps(), h.max_steps()));
  return Status::Ok();
}

Status AddRound(const std::string& study_dir, const Participant& p, const StudyRound& r,
                TrainingSet* set) {
  const std::string file =
      (std::filesystem::path(study_dir) / "participants" / p.id / r.file).string();
  ASSIGN_OR_RETURN(envs::Demonstrations demos, envs::ReadDemoFile(file));
  const proto::DemoHeader& h = demos.header;
  if (h.source() != proto::DEMO_SOURCE_HUMAN || h.participant() != p.id ||
      h.condition() != r.condition || h.level() != r.level) {
    return InvalidArgumentError(file + ": header says source " +
                                proto::DemoSource_Name(h.source()) + ", participant \"" +
                                h.participant() + "\", condition \"" + h.condition() +
                                "\", level \"" + h.level() + "\"; participant.json says HUMAN, " +
                                p.id + ", " + r.condition + ", " + r.level);
  }
  RETURN_IF_ERROR(MergeHeader(h, file, set));
  ++set->files;
  set->participants.insert(p.id);
  for (auto& e : demos.episodes) set->episodes.push_back(std::move(e));
  return Status::Ok();
}

std::string LowerCondition(const std::string& condition) {
  return condition == kNoComm ? "nocomm" : "withcomm";
}

}  // namespace

StatusOr<std::vector<TrainingSet>> BuildTrainingSets(const ReportOptions& o,
                                                     const std::vector<Participant>& participants,
                                                     const std::vector<std::string>& levels) {
  ASSIGN_OR_RETURN(std::set<std::string> keep, RatedParticipants(o, participants));
  std::vector<TrainingSet> sets;
  for (const std::string& level : levels) {
    for (const char* condition : {kNoComm, kWithComm}) {
      TrainingSet set;
      set.path = "demos/" + level + "_" + LowerCondition(condition) + ".demo";
      for (const Participant& p : participants) {
        if (!keep.count(p.id)) continue;
        for (const StudyRound& r : p.rounds) {
          if (r.practice || r.level != level || r.condition != condition) continue;
          if (o.wins_only && !r.won) continue;
          RETURN_IF_ERROR(AddRound(o.study_dir, p, r, &set));
        }
      }
      sets.push_back(std::move(set));
    }
  }
  return sets;
}


StatusOr<std::map<std::string, double>> ParseRatings(const std::string& text, const std::string& file) {
  nlohmann::json j = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return InvalidArgumentError(file + ": not JSON");
  if (!j.is_object()) return InvalidArgumentError(file + ": expected an object {\"<id>\": rating}");
  std::map<std::string, double> ratings;
  for (auto it = j.begin(); it != j.end(); ++it) {
    if (!IsValidName(it.key())) {
      return InvalidArgumentError(file + ": " + nlohmann::json(it.key()).dump(-1, ' ', false,
                                  nlohmann::json::error_handler_t::replace) + " is not a participant id");
    }
    if (!it->is_number() || !std::isfinite(it->get<double>())) {
      return InvalidArgumentError(file + ": " + it.key() + ": expected a number, got " + it->type_name());
    }
    ratings[it.key()] = it->get<double>();
  }
  return ratings;
}

}  // namespace mixture::study
