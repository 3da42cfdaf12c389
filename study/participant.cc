#include "study/participant.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <set>
#include <tuple>

#include <nlohmann/json.hpp>

#include "common/file_util.h"

namespace mixture::study {
namespace {

using nlohmann::json;

// Where in which file a value sits, for error messages.
struct Where {
  const std::string& file;
  std::string field;
  Where At(const std::string& key) const {
    return {file, field.empty() ? key : field + "." + key};
  }
  Where At(size_t index) const { return {file, field + "[" + std::to_string(index) + "]"}; }
  Status Error(const std::string& what) const {
    return InvalidArgumentError(file + ": " + (field.empty() ? "" : field + ": ") + what);
  }
};

std::string Quoted(const std::string& s) { return json(s).dump(); }

std::string Num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.6g", v);
  return buf;
}

Status ExpectType(const json& j, json::value_t type, const char* name, const Where& w) {
  if (j.type() == type) return Status::Ok();
  if (type == json::value_t::number_integer && j.is_number_unsigned()) return Status::Ok();
  return w.Error(std::string("expected ") + name + ", got " + j.type_name());
}

StatusOr<const json*> Member(const json& obj, const std::string& key, const Where& w) {
  auto it = obj.find(key);
  if (it == obj.end()) return w.At(key).Error("missing");
  return &*it;
}

StatusOr<std::string> GetString(const json& obj, const std::string& key, const Where& w) {
  ASSIGN_OR_RETURN(const json* j, Member(obj, key, w));
  RETURN_IF_ERROR(ExpectType(*j, json::value_t::string, "a string", w.At(key)));
  return j->get<std::string>();
}

StatusOr<bool> GetBool(const json& obj, const std::string& key, const Where& w) {
  ASSIGN_OR_RETURN(const json* j, Member(obj, key, w));
  RETURN_IF_ERROR(ExpectType(*j, json::value_t::boolean, "true or false", w.At(key)));
  return j->get<bool>();
}

// An integer in [lo, hi] (4.0 is not an integer: counts are written as integers).
StatusOr<int> GetInt(const json& obj, const std::string& key, int lo, int hi, const Where& w) {
  ASSIGN_OR_RETURN(const json* j, Member(obj, key, w));
  if (!j->is_number_integer()) {
    return w.At(key).Error(std::string("expected an integer, got ") + j->type_name());
  }
  const double v = j->get<double>();
  if (v < lo || v > hi) {
    return w.At(key).Error(Num(v) + " outside [" + std::to_string(lo) + ", " +
                           std::to_string(hi) + "]");
  }
  return static_cast<int>(j->get<int64_t>());
}

StatusOr<double> GetNumber(const json& obj, const std::string& key, double lo, double hi,
                           const Where& w) {
  ASSIGN_OR_RETURN(const json* j, Member(obj, key, w));
  if (!j->is_number()) return w.At(key).Error(std::string("expected a number, got ") +
                                              j->type_name());
  const double v = j->get<double>();
  if (!std::isfinite(v) || v < lo || v > hi) {
    return w.At(key).Error(Num(v) + " outside [" + Num(lo) + ", " + Num(hi) + "]");
  }
  return v;
}

Status CheckCondition(const std::string& s, const Where& w) {
  if (IsValidCondition(s)) return Status::Ok();
  return w.Error(Quoted(s) + " is not " + kNoComm + " or " + kWithComm);
}

Status CheckName(const std::string& s, const Where& w) {
  if (IsValidName(s)) return Status::Ok();
  return w.Error(Quoted(s) + " is not 1 to 32 characters of [A-Za-z0-9_-]");
}

StatusOr<StudyCell> ParseCell(const json& j, const Where& w) {
  RETURN_IF_ERROR(ExpectType(j, json::value_t::object, "an object", w));
  StudyCell cell;
  ASSIGN_OR_RETURN(cell.condition, GetString(j, "condition", w));
  RETURN_IF_ERROR(CheckCondition(cell.condition, w.At("condition")));
  ASSIGN_OR_RETURN(cell.level, GetString(j, "level", w));
  RETURN_IF_ERROR(CheckName(cell.level, w.At("level")));
  return cell;
}

StatusOr<StudyRound> ParseRound(const json& j, const Where& w) {
  ASSIGN_OR_RETURN(StudyCell cell, ParseCell(j, w));
  StudyRound r;
  r.condition = cell.condition;
  r.level = cell.level;
  ASSIGN_OR_RETURN(r.round, GetInt(j, "round", 0, 9999, w));
  ASSIGN_OR_RETURN(r.practice, GetBool(j, "practice", w));
  ASSIGN_OR_RETURN(r.file, GetString(j, "file", w));
  // The file name is fixed by the round, so it can name nothing outside the folder.
  const std::string expected = r.condition + "_" + r.level + "_" + (r.practice ? "p" : "r") +
                               std::to_string(r.round) + ".demo";
  if (r.file != expected) {
    return w.At("file").Error(Quoted(r.file) + " is not " + Quoted(expected));
  }
  ASSIGN_OR_RETURN(r.won, GetBool(j, "won", w));
  ASSIGN_OR_RETURN(r.steps, GetInt(j, "steps", 0, 1000000, w));
  ASSIGN_OR_RETURN(r.score, GetNumber(j, "score", -1e9, 1e9, w));
  ASSIGN_OR_RETURN(r.fires_found, GetInt(j, "fires_found", 0, 1000000, w));
  ASSIGN_OR_RETURN(r.fires_extinguished, GetInt(j, "fires_extinguished", 0, 1000000, w));
  ASSIGN_OR_RETURN(r.seconds_per_step, GetNumber(j, "seconds_per_step", 0, 86400, w));
  // Since issue 32: absent (older files) or null (no step had a choice) is NaN.
  for (auto [key, out, hi] : {std::tuple<const char*, double*, double>{"decision_seconds", &r.decision_seconds, 86400},
                              {"unchosen_share", &r.unchosen_share, 1}, {"away_seconds", &r.away_seconds, 1e7}}) {
    if (!j.contains(key) || j[key].is_null()) continue;
    ASSIGN_OR_RETURN(*out, GetNumber(j, key, 0, hi, w));
  }
  return r;
}

StatusOr<Questionnaire> ParseQuestionnaire(const json& j, const Where& w) {
  RETURN_IF_ERROR(ExpectType(j, json::value_t::object, "an object", w));
  Questionnaire q;
  ASSIGN_OR_RETURN(const json* tlx, Member(j, "tlx", w));
  const Where wt = w.At("tlx");
  RETURN_IF_ERROR(ExpectType(*tlx, json::value_t::object, "an object", wt));
  for (int i = 0; i < kTlxSubscales; ++i) {
    ASSIGN_OR_RETURN(q.tlx[i], GetNumber(*tlx, kTlxSubscaleNames[i], 0, 100, wt));
    if (std::fmod(q.tlx[i], 5.0) != 0) {
      return wt.At(kTlxSubscaleNames[i]).Error(Num(q.tlx[i]) + " is not a multiple of 5");
    }
  }
  if (tlx->size() != kTlxSubscales) {
    return wt.Error("expected exactly the six subscales, got " + std::to_string(tlx->size()) +
                    " keys");
  }
  auto sus = j.find("sus");
  if (sus == j.end() || sus->is_null() || *sus == json(std::vector<int>(kSusItems, 0))) {
    ASSIGN_OR_RETURN(q.tlx_score, RawTlx(q.tlx));
    return q;  // the SUS form is not answered yet
  }
  const Where ws = w.At("sus");
  RETURN_IF_ERROR(ExpectType(*sus, json::value_t::array, "an array", ws));
  if (sus->size() != kSusItems) {
    return ws.Error("expected 10 answers, got " + std::to_string(sus->size()));
  }
  for (int i = 0; i < kSusItems; ++i) {
    const json& a = (*sus)[i];
    if (!a.is_number_integer() || a.get<double>() < 1 || a.get<double>() > 5) {
      return ws.At(i).Error(a.dump() + " is not an answer 1-5");
    }
    q.sus[i] = a.get<int>();
  }
  q.has_sus = true;
  ASSIGN_OR_RETURN(q.tlx_score, RawTlx(q.tlx));
  ASSIGN_OR_RETURN(q.sus_score, SusScore(q.sus));
  return q;
}

Status ParseRounds(const json& root, const Where& w, Participant* p) {
  ASSIGN_OR_RETURN(const json* rounds, Member(root, "rounds", w));
  const Where wr = w.At("rounds");
  RETURN_IF_ERROR(ExpectType(*rounds, json::value_t::array, "an array", wr));
  std::set<std::string> files;
  for (size_t i = 0; i < rounds->size(); ++i) {
    ASSIGN_OR_RETURN(StudyRound r, ParseRound((*rounds)[i], wr.At(i)));
    if (!files.insert(r.file).second) {
      return wr.At(i).At("file").Error(Quoted(r.file) + " appears twice");
    }
    p->rounds.push_back(std::move(r));
  }
  return Status::Ok();
}

Status ParseOrderAndDemographics(const json& root, const Where& w, Participant* p) {
  ASSIGN_OR_RETURN(const json* order, Member(root, "order", w));
  RETURN_IF_ERROR(ExpectType(*order, json::value_t::array, "an array", w.At("order")));
  for (size_t i = 0; i < order->size(); ++i) {
    ASSIGN_OR_RETURN(StudyCell cell, ParseCell((*order)[i], w.At("order").At(i)));
    p->order.push_back(std::move(cell));
  }
  auto demo = root.find("demographics");  // optional: the protocol may ask for none
  if (demo == root.end()) return Status::Ok();
  const Where wd = w.At("demographics");
  RETURN_IF_ERROR(ExpectType(*demo, json::value_t::object, "an object", wd));
  for (auto it = demo->begin(); it != demo->end(); ++it) {
    if (it->is_string()) {
      p->demographics.emplace_back(it.key(), it->get<std::string>());
    } else if (it->is_number()) {
      p->demographics.emplace_back(it.key(), it->dump());
    } else {
      return wd.At(it.key()).Error(std::string("expected a string or number, got ") +
                                   it->type_name());
    }
  }
  return Status::Ok();
}

Status ParseQuestionnaires(const json& root, const Where& w, Participant* p) {
  ASSIGN_OR_RETURN(const json* qs, Member(root, "questionnaires", w));
  const Where wq = w.At("questionnaires");
  RETURN_IF_ERROR(ExpectType(*qs, json::value_t::object, "an object", wq));
  for (auto it = qs->begin(); it != qs->end(); ++it) {
    RETURN_IF_ERROR(CheckCondition(it.key(), wq));
    ASSIGN_OR_RETURN(p->questionnaires[it.key()], ParseQuestionnaire(*it, wq.At(it.key())));
  }
  return Status::Ok();
}

}  // namespace

bool IsValidName(const std::string& s) {
  if (s.empty() || s.size() > 32) return false;
  return std::all_of(s.begin(), s.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
           c == '_' || c == '-';
  });
}

bool IsValidCondition(const std::string& s) { return s == kNoComm || s == kWithComm; }

StatusOr<Participant> ParseParticipant(const std::string& text, const std::string& file) {
  const Where w{file, ""};
  json root;
  try {
    root = json::parse(text);
  } catch (const json::exception& e) {  // parse_error, and out_of_range for a number past a double
    return w.Error(std::string("not JSON (") + e.what() + ")");
  }
  RETURN_IF_ERROR(ExpectType(root, json::value_t::object, "an object", w));
  Participant p;
  ASSIGN_OR_RETURN(p.id, GetString(root, "id", w));
  RETURN_IF_ERROR(CheckName(p.id, w.At("id")));
  RETURN_IF_ERROR(ParseOrderAndDemographics(root, w, &p));
  RETURN_IF_ERROR(ParseRounds(root, w, &p));
  RETURN_IF_ERROR(ParseQuestionnaires(root, w, &p));
  ASSIGN_OR_RETURN(p.done, GetBool(root, "done", w));
  return p;
}

StatusOr<std::vector<Participant>> LoadParticipants(const std::string& study_dir) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::path(study_dir) / "participants";
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    return NotFoundError(dir.string() + ": no participants folder (is " + study_dir +
                         " a study directory?)");
  }
  std::vector<fs::path> folders;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    if (entry.is_directory()) folders.push_back(entry.path());
  }
  if (ec) return UnavailableError(dir.string() + ": " + ec.message());
  std::sort(folders.begin(), folders.end());
  std::vector<Participant> out;
  for (const fs::path& folder : folders) {
    const std::string file = (folder / "participant.json").string();
    if (!fs::exists(file, ec)) continue;  // joined a moment ago, not saved yet
    ASSIGN_OR_RETURN(std::string text, ReadFile(file));
    ASSIGN_OR_RETURN(Participant p, ParseParticipant(text, file));
    if (p.id != folder.filename().string()) {
      return InvalidArgumentError(file + ": id: " + Quoted(p.id) + " is not its folder's name " +
                                  Quoted(folder.filename().string()));
    }
    out.push_back(std::move(p));
  }
  return out;
}

}  // namespace mixture::study
