// RecordSession: the game behind `mixture record` (docs/human-demos.md). A person chooses each
// robot's environment action (and, with comm, its message) one robot at a time; the team steps
// when every robot has chosen, or every tick_seconds of wall-clock time in tick mode (robots
// without a choice stay and repeat their last message). Every finished round is appended to the
// output demo file (source HUMAN, the observations the robots had, the actions, the messages and
// the demonstrator's seconds per step), written atomically, then handed to `on_episode`.
// Round k plays the env seed Rng::DeriveSeed(seed, k), as episode k of `demos generate`.
// Thread-safe: one mutex guards the whole game; a tick thread runs in tick mode.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "common/status.h"
#include "demo.pb.h"
#include "envs/env.h"
#include "core/env_spec.h"
#include "ui/page_session.h"
#include "ui/round_view.h"

namespace mixture::ui {

struct RecordOptions {
  std::shared_ptr<const core::EnvSpec> spec;
  std::string out;           // demo file; appended to when it exists (same preset and settings)
  bool with_comm = false;    // the demonstrator also picks each robot's message
  bool reveal = false;       // show every prey / fire, not only what the robots have seen
  double tick_seconds = 0;   // 0 = step when every robot has chosen
  int episodes = 0;          // rounds to record (0 = until the server stops)
  // The page is away (a closed tab, a lost connection) when it has sent no request for this
  // long; a round pauses then (in tick mode no step is taken) and resumes at its next request,
  // the time away stored per step apart from the step's seconds. < 0: the default, 2 s
  // without a tick, else half the tick within [0.5, 2] s (a visible page polls every 150 ms
  // while playing). 0: never away.
  double absent_seconds = -1;
  uint64_t seed = 0;
  // Written into the file's header (user study); empty outside a study.
  std::string participant, condition, level;
  // Called (outside the game's lock) after a round was written to the file, e.g. to publish it.
  std::function<void(const proto::DemoEpisode&)> on_episode;
};

// Upper bounds of the options (documented in docs/human-demos.md).
inline constexpr double kMaxTickSeconds = 600;
inline constexpr int kMaxEpisodes = 100000;

class RecordSession : public PageSession {
 public:
  // Checks the options; reads `out` when it exists (its header must match). Errors name the
  // flag or the file.
  static StatusOr<std::unique_ptr<RecordSession>> Create(RecordOptions options);
  ~RecordSession() override;

  nlohmann::json State() override;
  Reply Post(const std::string& verb, const nlohmann::json& body) override;
  std::string Mode() const override { return "record"; }

  // The page is back (a tab joined again): the time since its last request is stored as away
  // time when it is longer than the absence window, and a paused round resumes.
  void NoteContact();

  // Rounds in the file (earlier sessions' and this one's).
  int64_t rounds_recorded() const;
  // The last error of a file write, or why the step clock (the tick thread) stopped; OK when
  // none. The page shows it too.
  Status write_status() const;

 private:
  enum class Phase { kReady, kPlaying, kRoundOver, kFinished };
  explicit RecordSession(RecordOptions options);

  Reply Start();
  Reply Choose(const nlohmann::json& body, bool message);
  Reply Next();
  // Steps the team with the chosen actions (missing ones: stay) and records the step.
  void StepTeam();
  void BeginRound();
  void EndRound(bool won);
  void TickLoop();
  // Every request of the page: the time since the last one, when it is longer than the
  // absence window (or the tick paused the round), is away time of the current step.
  void Touch(double now);
  nlohmann::json RoundsJson() const;

  RecordOptions o_;
  const core::EnvSpec& spec_;
  std::unique_ptr<envs::Env> env_;
  RoundView view_;
  proto::DemoHeader header_;

  // Guards *env_ and view_ (their state) and episodes_, first_round_, phase_, round_,
  // version_, current_, actions_, messages_, last_messages_, step_started_, next_tick_,
  // last_contact_, paused_, the away and choice times, write_status_, results_, unpublished_
  // and stopping_. Not o_, spec_ or header_ (set before
  // the ticker starts, then only read) or ticker_ (started by Create, joined by the destructor).
  // on_episode is called with it released.
  mutable std::mutex mu_;
  // TickLoop waits on it (with mu_) until stopping_, or phase_ == kPlaying && now >=
  // next_tick_: Start and the destructor notify it; it also wakes every 100 ms while not
  // playing and at next_tick_ (so a Touch that moves next_tick_ is seen then).
  std::condition_variable tick_cv_;
  std::vector<proto::DemoEpisode> episodes_;  // the file's episodes
  int64_t first_round_ = 0;                   // rounds in the file when the session started
  Phase phase_ = Phase::kReady;
  int64_t round_ = 0;                         // index in the file of the round being played
  int64_t version_ = 0;
  proto::DemoEpisode current_;
  std::vector<int32_t> actions_, messages_, last_messages_;
  double step_started_ = 0;   // wall-clock seconds (steady) when the current step began
  double next_tick_ = 0;
  double absent_seconds_ = 0;  // the resolved absence window (0 = never away)
  double last_contact_ = 0;    // the page's last request (steady seconds)
  bool paused_ = false;        // tick mode: the page was away at a tick
  double step_away_ = 0, round_away_ = 0;  // away seconds in the current step / round
  int round_pauses_ = 0;
  // Seconds from the step's start to each robot's last action / message choice; -1 = none.
  std::vector<float> choice_at_, message_choice_at_;
  Status write_status_;
  struct RoundResult {
    int64_t round;
    bool won;
    int steps;
    int score;
  };
  std::vector<RoundResult> results_;
  bool unpublished_ = false;  // the newest round is written but not yet given to on_episode
  bool stopping_ = false;
  std::thread ticker_;
};

}  // namespace mixture::ui
