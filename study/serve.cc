#include "study/serve.h"

#include <algorithm>
#include <filesystem>

#include <google/protobuf/text_format.h>
#include <google/protobuf/util/message_differencer.h>

#include "common/file_util.h"
#include "common/text_proto.h"
#include "study/codes.h"
#include "study/protocol.h"
#include "study/serve_live.h"
#include "study/stats.h"
#include "ui/request_guard.h"

namespace mixture::study {

using nlohmann::json;
using ui::Reply;
using Clock = std::chrono::steady_clock;


namespace {

std::vector<std::string> Split(const std::string& path) {
  std::vector<std::string> parts;
  size_t at = 0;
  while (at <= path.size()) {
    const size_t slash = path.find('/', at);
    const size_t end = slash == std::string::npos ? path.size() : slash;
    if (end > at) parts.push_back(path.substr(at, end - at));
    if (slash == std::string::npos) break;
    at = slash + 1;
  }
  return parts;
}

bool IsToken(const std::string& t) {
  return t.size() == 32 && t.find_first_not_of("0123456789abcdef") == std::string::npos;
}

double Seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

}  // namespace

StatusOr<std::unique_ptr<StudySite>> StudySite::Create(proto::StudyProtocol protocol,
                                                       std::string study_dir, bool open_join) {
  RETURN_IF_ERROR(ValidateProtocol(protocol, "protocol"));
  RETURN_IF_ERROR(MakeDirs(study_dir + "/participants"));
  const std::string copy = study_dir + "/protocol.pbtxt";
  if (std::filesystem::exists(copy)) {
    proto::StudyProtocol served;
    RETURN_IF_ERROR(LoadTextProto(copy, &served));
    if (!google::protobuf::util::MessageDifferencer::Equals(served, protocol)) {
      return FailedPreconditionError(study_dir + " was served with another protocol (" + copy +
                                     "); use a new --dir");
    }
  } else {
    std::string text;
    google::protobuf::TextFormat::PrintToString(protocol, &text);
    RETURN_IF_ERROR(WriteFileAtomically(copy, text));
  }
  if (!open_join) {
    const auto codes = ReadCodes(study_dir);
    if (!codes.ok() && codes.status().code() == StatusCode::kNotFound) {
      return FailedPreconditionError(study_dir + " has no participant codes: issue them first with `mixture study "
                                     "codes --dir " + study_dir + " --count N` (docs/user-study.md), or give "
                                     "--open-join for a pilot on this machine");
    }
    RETURN_IF_ERROR(codes.status());
  }
  return std::unique_ptr<StudySite>(new StudySite(std::move(protocol), std::move(study_dir), open_join));
}

StudySite::StudySite(proto::StudyProtocol protocol, std::string study_dir, bool open_join)
    : protocol_(std::move(protocol)), dir_(std::move(study_dir)), open_join_(open_join) {}

StudySite::~StudySite() {
  std::vector<std::shared_ptr<ui::RecordSession>> sessions;
  {
    std::lock_guard<std::mutex> lock(mu_);
    for (auto& [id, live] : participants_) {
      sessions.push_back(std::move(live->session));
      sessions.push_back(std::move(live->finished));
    }
  }
  sessions.clear();  // joins their tick threads, which may wait for mu_
}

std::string StudySite::Page(const std::string& path) {
  if (path == "/") return "study.html";
  const std::vector<std::string> parts = Split(path);
  if (parts.size() == 6 && parts[0] == "study" && parts[1] == "p" && parts[4] == "play") {
    return "index.html";
  }
  return "";
}

Reply StudySite::Handle(const std::string& method, const std::string& path, const json& body) {
  Reply reply = Route(method, path, body);
  std::vector<std::shared_ptr<ui::RecordSession>> left;
  {
    std::lock_guard<std::mutex> lock(mu_);
    left.swap(graveyard_);
  }
  return reply;  // `left` goes here, outside mu_
}

Reply StudySite::Route(const std::string& method, const std::string& path, const json& body) {
  const std::vector<std::string> parts = Split(path);
  if (method == "POST" && parts.size() == 2 && parts[0] == "api" && parts[1] == "join") {
    return Join(body);
  }
  if (method == "GET" && parts.size() == 2 && parts[0] == "api" && parts[1] == "study") {
    return Reply::Ok({{"study", protocol_.name()}, {"welcome", protocol_.welcome()},
                      {"join", open_join_ ? "id" : "code"}});
  }
  // /api/p/<id>/<token>/<verb> and /study/p/<id>/<token>/play/<key>/api/<verb>
  if (parts.size() >= 5 && parts[1] == "p" && (parts[0] == "api" || parts[0] == "study")) {
    std::string rest;
    for (size_t i = 4; i < parts.size(); ++i) rest += (rest.empty() ? "" : "/") + parts[i];
    if (parts[0] == "study" && parts[4] != "play") return Reply::Error(404, "no such page: " + path);
    return ForParticipant(parts[2], parts[3], method, rest, body);
  }
  return Reply::Error(404, "no such page: " + path);
}

std::string StudySite::NextId() const {
  for (int k = 1;; ++k) {
    char id[16];
    std::snprintf(id, sizeof(id), "p%03d", k);
    if (!participants_.count(id) && !std::filesystem::exists(dir_ + "/participants/" + id)) return id;
  }
}

std::string StudySite::IdOfCode(const std::string& code) {
  auto it = codes_.find(code);
  if (it == codes_.end() && Clock::now() - codes_read_ > std::chrono::seconds(1)) {
    codes_read_ = Clock::now();
    if (auto codes = ReadCodes(dir_); codes.ok()) {
      codes_.clear();
      for (const auto& c : *codes) codes_[c.code] = c.id;
    }
    it = codes_.find(code);
  }
  return it == codes_.end() ? "" : it->second;
}

StatusOr<std::string> StudySite::JoiningId(const json& body) {
  if (open_join_) {
    if (!body.contains("id") || (body["id"].is_string() && body["id"].get<std::string>().empty())) return NextId();
    if (!body["id"].is_string()) return InvalidArgumentError("field \"id\" must be a string");
    const std::string id = body["id"].get<std::string>();
    if (!IsValidName(id)) return InvalidArgumentError("participant id: 1 to 32 characters of A-Z a-z 0-9 _ -");
    return id;
  }
  if (!body.contains("code") || !body["code"].is_string()) {
    return InvalidArgumentError("join with the code the experimenter gave you (field \"code\")");
  }
  const auto now = Clock::now();
  failed_joins_.erase(std::remove_if(failed_joins_.begin(), failed_joins_.end(),
                                     [&](Clock::time_point t) { return now - t > std::chrono::minutes(1); }),
                      failed_joins_.end());
  if (failed_joins_.size() >= kMaxFailedJoinsPerMinute) {
    return UnavailableError( "too many unknown codes in the last minute; wait a minute");
  }
  const std::string id = IdOfCode(CanonicalCode(body["code"].get<std::string>()));
  if (id.empty()) {
    failed_joins_.push_back(now);
    return NotFoundError("unknown code: check the code on your slip (letters and digits, e.g. abcd-efgh)");
  }
  return id;
}

Reply StudySite::Join(const json& body) {
  std::unique_lock<std::mutex> lock(mu_);
  auto joining = JoiningId(body);
  if (!joining.ok()) {
    const StatusCode c = joining.status().code();
    return Reply::Error(c == StatusCode::kUnavailable ? 429 : c == StatusCode::kNotFound ? 403 : 400,
                        joining.status().message());
  }
  const std::string id = *joining;
  if (!participants_.count(id) && participants_.size() >= static_cast<size_t>(kMaxParticipants)) {
    return Reply::Error(429, "the study already holds " + std::to_string(kMaxParticipants) + " participants");
  }
  auto live = LoadOrCreate(id);
  if (!live.ok()) return Reply::Error(400, live.status().message());
  Live& l = **live;
  const double idle = Seconds(Clock::now() - l.last_seen);
  if (!l.token.empty() && idle < kTabTimeoutSeconds) {
    return Reply::Error(409, "participant " + id + " is playing in another tab; close it (or wait " +
                                 std::to_string(static_cast<int>(kTabTimeoutSeconds - idle) + 1) +
                                 " s) to continue here");
  }
  l.token = ui::NewSecret();  // 32 hex digits from std::random_device
  l.last_seen = Clock::now();
  // A resumed round: the time the participant was away is not demonstration time.
  if (l.session) l.session->NoteContact();
  return Reply::Ok({{"id", id}, {"token", l.token}, {"stage", l.stage}});
}

Reply StudySite::ForParticipant(const std::string& id, const std::string& token,
                             const std::string& method, const std::string& rest, const json& body) {
  std::unique_lock<std::mutex> lock(mu_);
  auto it = participants_.find(id);
  if (!IsValidName(id) || it == participants_.end()) {
    return Reply::Error(404, "unknown participant (join first)");
  }
  Live& live = *it->second;
  if (!IsToken(token) || token != live.token) {
    return Reply::Error(403, "this tab no longer holds participant " + id +
                                 " (it joined in another tab); reload to join again");
  }
  live.last_seen = Clock::now();
  if (rest.rfind("play/", 0) == 0) return Play(live, method, rest.substr(5), body, lock);
  if (method == "GET" && rest == "status") return Status(live);
  if (method != "POST") return Reply::Error(404, "no such request: " + method + " " + rest);
  if (rest == "demographics") return Demographics(live, body);
  if (rest == "continue") return Continue(live);
  if (rest == "tlx") return Tlx(live, body);
  if (rest == "sus") return Sus(live, body);
  return Reply::Error(404, "no such request: " + rest);
}

Reply StudySite::Play(Live& live, const std::string& method, const std::string& rest,
                      const json& body, std::unique_lock<std::mutex>& lock) {
  const size_t slash = rest.find('/');
  const std::string key = rest.substr(0, slash);
  const std::string inner = slash == std::string::npos ? "" : rest.substr(slash + 1);
  mixture::Status ensured = EnsureSession(live);
  if (!ensured.ok()) return Reply::Error(500, ensured.message());
  std::shared_ptr<ui::RecordSession> session;
  if (key == live.session_key && live.session) {
    session = live.session;
  } else if (key == live.finished_key && live.finished) {
    if (method != "GET") return Reply::Error(409, "round " + key + " is over");
    session = live.finished;
  } else {
    return Reply::Error(404, "round " + key + " is not being played");
  }
  lock.unlock();  // the session's own lock from here; its on_episode takes mu_
  return ui::HandleSession(*session, method, inner, body);
}

}  // namespace mixture::study
