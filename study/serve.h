// StudySite: the site behind `mixture study serve` (docs/user-study.md). Participants join with an
// id (entered, or assigned), and walk through the protocol in their browser: demographics, for
// each condition its instructions, practice rounds, the condition's rounds (the record page,
// mounted per participant and round), the NASA-TLX and SUS forms; then a closing screen.
// Everything is stored under STUDY/participants/<id>/ as it happens (participant.json rewritten
// atomically, one demo file per round), so a closed browser resumes where it stopped.
// Participants join with the code the experimenter issued them (study/codes.h); a joined
// participant holds a random token that every request names in its path, so one participant
// cannot read or change another's data, nobody takes over a session by naming an id, and a second
// tab of a code in use is refused. Open join (typed or assigned ids, no codes) is for a pilot on
// this machine only (`study serve --open-join`, loopback).
// Thread-safe: one mutex guards the participants; each round's RecordSession has its own lock.
#pragma once

#include <chrono>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "study.pb.h"
#include "study/participant.h"
#include "ui/http_server.h"
#include "ui/record_session.h"

namespace mixture::study {

// Seconds after a tab's last request before its participant may join again (resume).
inline constexpr double kTabTimeoutSeconds = 8;
inline constexpr int kMaxParticipants = 10000;
// Unknown codes tried within a minute before join answers 429 for the rest of it.
inline constexpr size_t kMaxFailedJoinsPerMinute = 20;

class StudySite : public ui::HttpApp {
 public:
  // Creates STUDY (and STUDY/protocol.pbtxt, a copy of the protocol; an existing study must have
  // been served with the same protocol).
  // open_join: participants join with an id (typed or assigned) instead of a code.
  static StatusOr<std::unique_ptr<StudySite>> Create(proto::StudyProtocol protocol,
                                                     std::string study_dir, bool open_join = false);
  ~StudySite() override;

  std::string Page(const std::string& path) override;
  ui::Reply Handle(const std::string& method, const std::string& path,
                   const nlohmann::json& body) override;

  struct Live;  // one joined participant (study/serve_live.h)

 private:
  StudySite(proto::StudyProtocol protocol, std::string study_dir, bool open_join);
  // The participant id of a code (STUDY/codes.tsv, re-read for an unknown code at most once a
  // second, so that codes issued while serving work); "" when it is none. Under mu_.
  std::string IdOfCode(const std::string& code);
  // Join's id from the body: a code's participant, or (open join) the id given or assigned; or
  // the refusal.
  StatusOr<std::string> JoiningId(const nlohmann::json& body);

  ui::Reply Route(const std::string& method, const std::string& path, const nlohmann::json& body);
  ui::Reply Join(const nlohmann::json& body);
  ui::Reply ForParticipant(const std::string& id, const std::string& token, const std::string& method,
                        const std::string& rest, const nlohmann::json& body);
  ui::Reply Play(Live& live, const std::string& method, const std::string& rest,
                 const nlohmann::json& body, std::unique_lock<std::mutex>& lock);
  ui::Reply Status(Live& live);
  ui::Reply Demographics(Live& live, const nlohmann::json& body);
  ui::Reply Continue(Live& live);
  ui::Reply Tlx(Live& live, const nlohmann::json& body);
  ui::Reply Sus(Live& live, const nlohmann::json& body);

  StatusOr<Live*> LoadOrCreate(const std::string& id);
  mixture::Status Save(const Live& live);
  nlohmann::json ToJson(const Live& live) const;
  // The round being played (practice or not), its session created on first use.
  mixture::Status EnsureSession(Live& live);
  void RoundFinished(const std::string& id, const std::string& key, const proto::DemoEpisode& e);
  void Advance(Live& live);
  std::string NextId() const;

  const proto::StudyProtocol protocol_;
  const std::string dir_;
  const bool open_join_;
  std::map<std::string, std::string> codes_;  // code -> participant id (under mu_)
  std::chrono::steady_clock::time_point codes_read_{};
  std::vector<std::chrono::steady_clock::time_point> failed_joins_;  // the last minute's (under mu_)
  // Guards participants_ (the map and every field of every Live in it, the session and
  // finished pointers included) and graveyard_. Not protocol_ or dir_ (const), nor the
  // RecordSessions themselves (each has its own lock). Lock order: mu_, then a session's lock;
  // a session calls on_episode (RoundFinished, which takes mu_) with its own lock released, and
  // Play releases mu_ before it hands a request to a session.
  mutable std::mutex mu_;
  std::map<std::string, std::unique_ptr<Live>> participants_;
  // Sessions of left rounds, destroyed outside mu_ (their tick threads may be waiting for it).
  std::vector<std::shared_ptr<ui::RecordSession>> graveyard_;
};

}  // namespace mixture::study
