// A study's training sets (`study report`, docs/user-study.md): the non-practice rounds' demo
// files merged over participants per level and condition, filtered by --wins-only and
// --min-rating. Every file is read and checked (source HUMAN, the participant, condition and
// level participant.json names, one setting per set) before anything is written.
#pragma once

#include <map>
#include <set>
#include <string>
#include <vector>

#include "common/status.h"
#include "demo.pb.h"
#include "study/participant.h"
#include "study/report.h"

namespace mixture::study {

// The merged file of one level x condition.
struct TrainingSet {
  std::string path;  // relative to out_dir
  proto::DemoHeader header;
  std::vector<proto::DemoEpisode> episodes;
  std::set<std::string> participants;
  int files = 0;
};

// One set per level x condition (noComm first), in `levels` order; a set without kept rounds has
// files == 0.
StatusOr<std::vector<TrainingSet>> BuildTrainingSets(const ReportOptions& o,
                                                     const std::vector<Participant>& participants,
                                                     const std::vector<std::string>& levels);

// A ratings file's text ({"<participant id>": rating, ...}, --ratings): every key a valid id,
// every value a finite number; errors name `file`.
StatusOr<std::map<std::string, double>> ParseRatings(const std::string& text, const std::string& file);

}  // namespace mixture::study
