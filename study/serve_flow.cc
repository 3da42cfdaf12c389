// StudySite: a participant's path through the protocol, its forms and its files.
#include <algorithm>
#include <cmath>
#include <filesystem>

#include "common/file_util.h"
#include "core/env_spec.h"
#include "study/protocol.h"
#include "study/serve.h"
#include "study/serve_live.h"
#include "study/stats.h"

namespace mixture::study {

using nlohmann::json;
using ui::Reply;

namespace {

int NumLevels(const proto::StudyProtocol& p) { return p.levels_size(); }

const proto::StudyLevel& LevelNamed(const proto::StudyProtocol& p, const std::string& name) {
  for (const auto& l : p.levels()) {
    if (l.name() == name) return l;
  }
  return p.levels(0);
}

const proto::StudyCondition& ConditionNamed(const proto::StudyProtocol& p, const std::string& name) {
  for (const auto& c : p.conditions()) {
    if (c.name() == name) return c;
  }
  return p.conditions(0);
}

std::string PracticeLevel(const proto::StudyProtocol& p) {
  return p.practice_level().empty() ? p.levels(0).name() : p.practice_level();
}

// The round's decision measures from its per-robot choice times (issue 32 §1).
void RoundDecisions(const proto::DemoEpisode& e, StudyRound* r) {
  for (float a : e.away_seconds()) r->away_seconds += a;
  if (e.length() == 0 || e.choice_seconds_size() % e.length() != 0 || e.choice_seconds_size() == 0) return;
  const int n = e.choice_seconds_size() / e.length();
  double decisions = 0;
  int decided_steps = 0, unchosen = 0;
  for (int t = 0; t < e.length(); ++t) {
    float last = -1;
    for (int i = 0; i < n; ++i) {
      const float c = e.choice_seconds(t * n + i);
      unchosen += c < 0;
      last = std::max(last, c);
    }
    if (last >= 0) decisions += last, ++decided_steps;
  }
  r->unchosen_share = static_cast<double>(unchosen) / e.choice_seconds_size();
  if (decided_steps > 0) r->decision_seconds = decisions / decided_steps;
}

bool Playing(const std::string& stage) { return stage == "practice" || stage == "round"; }

json NumberOrNull(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

json RoundJson(const StudyRound& r) {
  return {{"condition", r.condition}, {"level", r.level}, {"round", r.round},
          {"practice", r.practice}, {"file", r.file}, {"won", r.won}, {"steps", r.steps},
          {"score", r.score}, {"fires_found", r.fires_found},
          {"fires_extinguished", r.fires_extinguished}, {"seconds_per_step", r.seconds_per_step},
          {"decision_seconds", NumberOrNull(r.decision_seconds)}, {"unchosen_share", NumberOrNull(r.unchosen_share)},
          {"away_seconds", r.away_seconds}};
}

// A text answer: bounded, printable (no control characters).
bool CleanText(const std::string& s) {
  if (s.size() > kMaxFreeText) return false;
  for (unsigned char c : s) {
    if (c < 0x20 || c == 0x7f) return false;
  }
  return true;
}

}  // namespace

// The cell being played or next: (condition, level) of the current block and level.
static StudyCell CurrentCell(const proto::StudyProtocol& p, const StudySite::Live& live);

StudyCell CurrentCell(const proto::StudyProtocol& p, const StudySite::Live& live) {
  const size_t at = static_cast<size_t>(live.block * NumLevels(p) + live.level_index);
  return at < live.p.order.size() ? live.p.order[at] : StudyCell{};
}

static std::string SessionKey(const proto::StudyProtocol& p, const StudySite::Live& live) {
  const StudyCell cell = CurrentCell(p, live);
  if (live.stage == "practice") {
    return cell.condition + "_" + PracticeLevel(p) + "_p" + std::to_string(live.practice_played);
  }
  return cell.condition + "_" + cell.level + "_r" + std::to_string(live.round);
}

json StudySite::ToJson(const Live& live) const {
  json order = json::array();
  for (const StudyCell& c : live.p.order) order.push_back({{"condition", c.condition}, {"level", c.level}});
  json demographics = json::object();
  for (const auto& [k, v] : live.p.demographics) demographics[k] = v;
  json rounds = json::array();
  for (const StudyRound& r : live.p.rounds) rounds.push_back(RoundJson(r));
  json questionnaires = json::object();
  for (const auto& [condition, q] : live.p.questionnaires) {
    json tlx = json::object();
    for (int i = 0; i < kTlxSubscales; ++i) tlx[kTlxSubscaleNames[i]] = q.tlx[i];
    questionnaires[condition] = {{"tlx", tlx}};
    if (q.has_sus) questionnaires[condition]["sus"] = q.sus;  // written once answered
  }
  return {{"id", live.p.id}, {"order", order}, {"demographics", demographics},
          {"rounds", rounds}, {"questionnaires", questionnaires}, {"done", live.p.done},
          {"progress", {{"stage", live.stage}, {"block", live.block},
                        {"level_index", live.level_index}, {"round", live.round},
                        {"practice_played", live.practice_played}}}};
}

mixture::Status StudySite::Save(const Live& live) {
  const std::string folder = dir_ + "/participants/" + live.p.id;
  RETURN_IF_ERROR(MakeDirs(folder));
  return WriteFileAtomically(folder + "/participant.json", ToJson(live).dump(2) + "\n");
}

StatusOr<StudySite::Live*> StudySite::LoadOrCreate(const std::string& id) {
  if (auto it = participants_.find(id); it != participants_.end()) return it->second.get();
  auto live = std::make_unique<Live>();
  const std::string file = dir_ + "/participants/" + id + "/participant.json";
  if (std::filesystem::exists(file)) {
    ASSIGN_OR_RETURN(std::string text, ReadFile(file));
    ASSIGN_OR_RETURN(live->p, ParseParticipant(text, file));
    const json j = json::parse(text, nullptr, false);
    const json progress = j.is_object() ? j.value("progress", json::object()) : json::object();
    live->stage = progress.value("stage", std::string("done"));
    live->block = progress.value("block", 0);
    live->level_index = progress.value("level_index", 0);
    live->round = progress.value("round", 0);
    live->practice_played = progress.value("practice_played", 0);
    const bool known = live->stage == "demographics" || live->stage == "instructions" ||
                       Playing(live->stage) || live->stage == "tlx" || live->stage == "sus" ||
                       live->stage == "done";
    if (!known || live->block < 0 || live->block > protocol_.conditions_size() ||
        live->level_index < 0 || live->level_index >= NumLevels(protocol_) || live->round < 0 ||
        live->round >= protocol_.rounds_per_cell() || live->practice_played < 0 ||
        live->practice_played > protocol_.practice_rounds() ||
        live->p.order.size() != static_cast<size_t>(protocol_.conditions_size() * NumLevels(protocol_))) {
      return DataLossError(file + ": progress does not fit the protocol");
    }
  } else {
    live->p.id = id;
    live->p.order = ParticipantOrder(protocol_, id);
    live->stage = protocol_.demographics_size() > 0 ? "demographics" : "instructions";
    RETURN_IF_ERROR(Save(*live));
  }
  Live* raw = live.get();
  participants_[id] = std::move(live);
  return raw;
}

mixture::Status StudySite::EnsureSession(Live& live) {
  if (!Playing(live.stage)) return mixture::Status::Ok();
  const std::string key = SessionKey(protocol_, live);
  if (live.session && live.session_key == key) return mixture::Status::Ok();
  const StudyCell cell = CurrentCell(protocol_, live);
  const bool practice = live.stage == "practice";
  const proto::StudyLevel& level = LevelNamed(protocol_, practice ? PracticeLevel(protocol_) : cell.level);
  ASSIGN_OR_RETURN(auto spec, core::MakeEnvSpec(level.preset(), {level.n_fires(), level.max_steps()}));
  ui::RecordOptions o;
  o.spec = spec;
  o.out = dir_ + "/participants/" + live.p.id + "/" + key + ".demo";
  std::filesystem::remove(o.out);  // a round interrupted after its file was written replays
  o.with_comm = ConditionNamed(protocol_, cell.condition).with_comm();
  o.reveal = protocol_.reveal();
  o.tick_seconds = protocol_.tick_seconds();
  o.episodes = 1;
  o.seed = RoundSeed(protocol_, live.p.id, level.name(), practice ? live.practice_played : live.round,
                     practice);
  o.participant = live.p.id;
  o.condition = cell.condition;
  o.level = level.name();
  o.on_episode = [this, id = live.p.id, key](const proto::DemoEpisode& e) { RoundFinished(id, key, e); };
  ASSIGN_OR_RETURN(auto session, ui::RecordSession::Create(std::move(o)));
  if (live.session) graveyard_.push_back(std::move(live.session));
  live.session = std::shared_ptr<ui::RecordSession>(std::move(session));
  live.session_key = key;
  return mixture::Status::Ok();
}

void StudySite::RoundFinished(const std::string& id, const std::string& key,
                              const proto::DemoEpisode& e) {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = participants_.find(id);
  if (it == participants_.end() || it->second->session_key != key) return;
  Live& live = *it->second;
  const json state = live.session->State();
  const StudyCell cell = CurrentCell(protocol_, live);
  StudyRound r;
  r.practice = live.stage == "practice";
  r.condition = cell.condition;
  r.level = r.practice ? PracticeLevel(protocol_) : cell.level;
  r.round = r.practice ? live.practice_played : live.round;
  r.file = key + ".demo";
  r.won = e.won();
  r.steps = e.length();
  const json& last = state["last_round"];
  r.score = last.is_object() ? last.value("score", 0.0) : 0.0;
  const json stats = state.value("stats", json::object());
  r.fires_found = stats.value("fires_found", 0);
  r.fires_extinguished = stats.value("fires_extinguished", 0);
  double seconds = 0;
  for (float s : e.step_seconds()) seconds += s;
  r.seconds_per_step = e.length() > 0 ? seconds / e.length() : 0;
  RoundDecisions(e, &r);
  live.p.rounds.push_back(r);
  live.finished = std::move(live.session);
  live.finished_key = key;
  live.session_key.clear();
  if (r.practice) {
    ++live.practice_played;
    if (live.practice_played >= protocol_.practice_rounds()) live.stage = "round";
  } else {
    Advance(live);
  }
  (void)Save(live);  // a full disk: the page keeps going, the next save retries
}

void StudySite::Advance(Live& live) {
  if (++live.round < protocol_.rounds_per_cell()) return;
  live.round = 0;
  if (++live.level_index < NumLevels(protocol_)) return;
  live.level_index = 0;
  live.stage = "tlx";
}

Reply StudySite::Status(Live& live) {
  mixture::Status ensured = EnsureSession(live);
  if (!ensured.ok()) return Reply::Error(500, ensured.message());
  const StudyCell cell = CurrentCell(protocol_, live);
  const int levels = NumLevels(protocol_);
  int cells_done = live.block * levels + live.level_index;
  if (live.stage == "done") cells_done = static_cast<int>(live.p.order.size());
  if (live.stage == "tlx" || live.stage == "sus") cells_done = (live.block + 1) * levels;
  json s = {{"id", live.p.id}, {"stage", live.stage}, {"study", protocol_.name()},
            {"welcome", protocol_.welcome()}, {"condition", cell.condition}, {"level", cell.level},
            {"round", live.round}, {"rounds_per_cell", protocol_.rounds_per_cell()},
            {"practice_played", live.practice_played},
            {"practice_rounds", protocol_.practice_rounds()},
            {"cells_done", cells_done}, {"cells_total", live.p.order.size()},
            {"tick_seconds", protocol_.tick_seconds()}, {"done", live.p.done}};
  if (live.stage == "instructions") {
    s["instructions"] = ConditionNamed(protocol_, cell.condition).instructions();
    s["with_comm"] = ConditionNamed(protocol_, cell.condition).with_comm();
  }
  if (live.stage == "demographics") {
    json fields = json::array();
    for (const auto& d : protocol_.demographics()) {
      fields.push_back({{"name", d.name()}, {"label", d.label()},
                        {"choices", std::vector<std::string>(d.choices().begin(), d.choices().end())}});
    }
    s["demographics"] = fields;
  }
  if (live.stage == "tlx") {
    s["tlx_subscales"] = std::vector<std::string>(kTlxSubscaleNames, kTlxSubscaleNames + kTlxSubscales);
  }
  if (Playing(live.stage)) {
    s["play_url"] = "/study/p/" + live.p.id + "/" + live.token + "/play/" + live.session_key + "/";
    s["round_key"] = live.session_key;
  }
  if (!live.p.rounds.empty()) s["last_round"] = RoundJson(live.p.rounds.back());
  return Reply::Ok(s);
}

Reply StudySite::Demographics(Live& live, const json& body) {
  if (live.stage != "demographics") return Reply::Error(409, "the questionnaire is already answered");
  const json answers = body.value("answers", json());
  if (!answers.is_object()) return Reply::Error(400, "field \"answers\" must be an object");
  std::vector<std::pair<std::string, std::string>> kept;
  for (const auto& d : protocol_.demographics()) {
    auto it = answers.find(d.name());
    if (it == answers.end() || !it->is_string()) {
      return Reply::Error(400, "answer \"" + d.name() + "\" is missing (a string)");
    }
    const std::string v = it->get<std::string>();
    if (d.choices_size() > 0 && std::find(d.choices().begin(), d.choices().end(), v) == d.choices().end()) {
      return Reply::Error(400, "answer \"" + d.name() + "\" is not one of its choices");
    }
    if (!CleanText(v)) {
      return Reply::Error(400, "answer \"" + d.name() + "\": at most 200 printable characters");
    }
    kept.emplace_back(d.name(), v);
  }
  if (answers.size() != kept.size()) return Reply::Error(400, "answers name a field the study does not ask");
  live.p.demographics = kept;
  live.stage = "instructions";
  mixture::Status st = Save(live);
  return st.ok() ? Reply::Ok({{"ok", true}}) : Reply::Error(500, st.message());
}

Reply StudySite::Continue(Live& live) {
  if (live.stage == "instructions") {
    live.stage = protocol_.practice_rounds() > 0 ? "practice" : "round";
  } else if (live.stage == "practice") {
    if (live.session) graveyard_.push_back(std::move(live.session));  // a practice round left
    live.session_key.clear();
    live.stage = "round";
  } else {
    return Reply::Error(409, "nothing to continue from stage " + live.stage);
  }
  mixture::Status st = Save(live);
  return st.ok() ? Reply::Ok({{"ok", true}}) : Reply::Error(500, st.message());
}

Reply StudySite::Tlx(Live& live, const json& body) {
  if (live.stage != "tlx") return Reply::Error(409, "the NASA-TLX form is not due (stage " + live.stage + ")");
  Questionnaire q;
  for (int i = 0; i < kTlxSubscales; ++i) {
    auto it = body.find(kTlxSubscaleNames[i]);
    if (it == body.end() || !it->is_number_integer()) {
      return Reply::Error(400, std::string("TLX ") + kTlxSubscaleNames[i] + ": an integer is required");
    }
    const int64_t v = it->get<int64_t>();
    if (v < 0 || v > 100 || v % 5 != 0) {
      return Reply::Error(400, std::string("TLX ") + kTlxSubscaleNames[i] + ": 0 to 100 in steps of 5");
    }
    q.tlx[i] = static_cast<double>(v);
  }
  if (body.size() != static_cast<size_t>(kTlxSubscales)) {
    return Reply::Error(400, "TLX: exactly the six subscales");
  }
  auto score = RawTlx(q.tlx);
  if (!score.ok()) return Reply::Error(400, score.status().message());
  q.tlx_score = *score;
  live.p.questionnaires[CurrentCell(protocol_, live).condition] = q;
  live.stage = "sus";
  mixture::Status st = Save(live);
  return st.ok() ? Reply::Ok({{"ok", true}}) : Reply::Error(500, st.message());
}

Reply StudySite::Sus(Live& live, const json& body) {
  if (live.stage != "sus") return Reply::Error(409, "the SUS form is not due (stage " + live.stage + ")");
  const json answers = body.value("answers", json());
  if (!answers.is_array() || answers.size() != static_cast<size_t>(kSusItems)) {
    return Reply::Error(400, "SUS: \"answers\" must be the ten answers");
  }
  const std::string condition = CurrentCell(protocol_, live).condition;
  Questionnaire& q = live.p.questionnaires[condition];
  std::array<int, kSusItems> sus{};
  for (int i = 0; i < kSusItems; ++i) {
    if (!answers[i].is_number_integer() || answers[i].get<int64_t>() < 1 || answers[i].get<int64_t>() > 5) {
      return Reply::Error(400, "SUS item " + std::to_string(i + 1) + ": an integer 1 to 5");
    }
    sus[i] = answers[i].get<int>();
  }
  auto score = SusScore(sus);
  if (!score.ok()) return Reply::Error(400, score.status().message());
  q.sus = sus;
  q.sus_score = *score;
  q.has_sus = true;
  if (++live.block >= protocol_.conditions_size()) {
    live.stage = "done";
    live.p.done = true;
    live.block = protocol_.conditions_size() - 1;  // stays on the last block's cells
    live.level_index = NumLevels(protocol_) - 1;
  } else {
    live.stage = "instructions";
    live.practice_played = 0;
  }
  mixture::Status st = Save(live);
  return st.ok() ? Reply::Ok({{"ok", true}}) : Reply::Error(500, st.message());
}

}  // namespace mixture::study
