// WatchSession: the viewing side of the page (`mixture watch`, docs/human-demos.md "Watch
// mode"). It plays episodes of a checkpoint's policy (actor/policy_probe.h: the training
// model's forward pass, sampled actions), or replays a demonstration file's episodes by their
// actions, in an env the page draws with everything revealed. A background thread advances
// one team step every 0.5 s / speed while playing; POST /api/control plays, pauses, steps and
// sets the speed.
//
// Following a run (`--run-id`): the same as a checkpoint, the policy refreshed from a feed of
// the run's newest PolicyWeights at the start of every episode; episodes 0 = unlimited.
//
// Episodes: checkpoint (and run) episode k plays env seed DeriveSeed(DeriveSeed(seed, 0), k) (env 0 of a
// one-env VectorEnv seeded `seed`); demo episode k replays DeriveSeed(header.seed, k), the seed
// `demos generate` and `record` gave it, and checks every recorded observation against the
// env's: a difference is reported once as the state's "error" line and the replay goes on.
// An episode's last frame is shown for one step before the next episode begins; after the
// last episode the status is "finished" and playback stops.
//
// Thread-safe: one mutex (mu_) guards the whole session — env, view, source and counters —
// and is held by the playback thread while it steps; State() and Post() take it too.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "common/status.h"
#include "envs/env.h"
#include "core/env_spec.h"
#include "core/flat_weights.h"
#include "core/trainer_config.h"
#include "ui/page_session.h"
#include "ui/round_view.h"

namespace mixture::ui {

// Speed bounds of POST /api/control {"command": "speed"} (steps per 0.5 s).
inline constexpr double kMinWatchSpeed = 0.1;
inline constexpr double kMaxWatchSpeed = 50;
inline constexpr double kWatchStepSeconds = 0.5;  // at speed 1
inline constexpr int kMaxWatchEpisodes = 100000;
inline constexpr size_t kShownEpisodes = 100;  // "rounds" lists the last 100 episodes

struct WatchOptions {
  bool playing = true;  // start playing (false: paused until "play" or "step")
  double speed = 1.0;   // in [kMinWatchSpeed, kMaxWatchSpeed]
};

// One PolicyWeights sample of a run.
struct PolicyUpdate {
  core::FlatWeights weights;
  int64_t version = -1;
  int64_t iteration = 0;
};
// Called at every episode start (with the session's lock held; must not block): fills *update
// with the newest weights that arrived since the last call and returns true, or returns false.
using PolicyFeed = std::function<bool(PolicyUpdate* update)>;

class WatchSession : public PageSession {
 public:
  // Plays `episodes` episodes of the policy in checkpoint directory `dir` (RUN/best).
  static StatusOr<std::unique_ptr<WatchSession>> FromCheckpoint(const std::string& dir,
                                                                int episodes, uint64_t seed,
                                                                WatchOptions options = {});
  // Replays the episodes of demo file `file` (the first `max_episodes`, 0 = all).
  static StatusOr<std::unique_ptr<WatchSession>> FromDemos(const std::string& file,
                                                           int max_episodes = 0,
                                                           WatchOptions options = {});
  // Follows run `run_id` (trained with `config`): starts from `first`, then takes the feed's
  // newest weights at every episode start. `episodes` 0 = until the server stops.
  static StatusOr<std::unique_ptr<WatchSession>> FromRun(const core::TrainerConfig& config,
                                                         const std::string& run_id,
                                                         const PolicyUpdate& first, PolicyFeed feed,
                                                         int episodes, uint64_t seed,
                                                         WatchOptions options = {});
  ~WatchSession() override;

  nlohmann::json State() override;
  Reply Post(const std::string& verb, const nlohmann::json& body) override;
  std::string Mode() const override { return "watch"; }

  // Where episodes come from (internal; defined in ui/watch_source.h).
  class Source;

  // For tests and the CLI: the env being shown (call with no concurrent playback, i.e. paused),
  // whether every episode has ended, and the first replay mismatch (OK when none).
  const envs::Env& env() const { return *env_; }
  bool finished() const;
  Status error() const;

 private:
  WatchSession(std::unique_ptr<Source> source, WatchOptions options);

  Reply Control(const nlohmann::json& body);
  // Advances one team step, or to the next episode after an episode's last frame (mu_ held).
  void Advance();
  void TakeStep();
  void BeginEpisode(int episode);
  void EndEpisode(bool won);
  void Report(const std::string& mismatch);
  void PlayLoop();
  double Interval() const { return kWatchStepSeconds / speed_; }
  nlohmann::json RobotsJson() const;
  nlohmann::json EpisodesJson() const;
  nlohmann::json WatchJson() const;

  std::unique_ptr<Source> source_;
  const core::EnvSpec& spec_;
  std::unique_ptr<envs::Env> env_;
  RoundView view_;

  // Guards the state of *source_, *env_ (env() reads it unlocked, while paused) and view_, and
  // playing_, speed_, version_, episode_, episode_over_, finished_, next_step_, actions_,
  // messages_, rewards_, attention_, message_vectors_, results_, steps_to_win_sum_,
  // episodes_done_, error_ and stopping_. Not spec_, the pointers source_ and env_ (set by the
  // constructor) or player_ (started by the constructor, joined by the destructor).
  mutable std::mutex mu_;
  // PlayLoop waits on it (with mu_) until stopping_, or playing_ && now >= next_step_ (a timed
  // wait for next_step_); Post (after play, pause, step or speed) and the destructor notify it.
  std::condition_variable cv_;
  bool playing_;
  double speed_;
  int64_t version_ = 0;
  int episode_ = 0;
  bool episode_over_ = false;  // the episode's last frame is on display
  bool finished_ = false;
  std::chrono::steady_clock::time_point next_step_;  // playback's next step
  std::vector<int32_t> actions_, messages_;  // of the last step (-1 before the first)
  std::vector<float> rewards_;
  std::vector<std::vector<float>> attention_, message_vectors_;  // of the last step
  struct EpisodeResult {
    int episode;
    bool won;
    int steps;
    int score;
  };
  std::vector<EpisodeResult> results_;  // the last kShownEpisodes
  double steps_to_win_sum_ = 0;          // over every finished episode
  int64_t episodes_done_ = 0;
  std::string error_;      // first mismatch, empty when none
  bool stopping_ = false;
  std::thread player_;
};

}  // namespace mixture::ui
