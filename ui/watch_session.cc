#include "ui/watch_session.h"

#include <cmath>

#include "common/logging.h"
#include "common/rng.h"
#include "envs/demos/demo_io.h"
#include "envs/predator_prey.h"
#include "actor/policy_probe.h"
#include "ui/watch_source.h"

namespace mixture::ui {
namespace {

using Clock = std::chrono::steady_clock;

// Rows as a JSON array of arrays, null when there are none.
nlohmann::json Matrix(const std::vector<std::vector<float>>& rows) {
  if (rows.empty()) return nullptr;
  nlohmann::json m = nlohmann::json::array();
  for (const auto& row : rows) m.push_back(row);
  return m;
}

Status CheckOptions(const WatchOptions& o) {
  if (!(o.speed >= kMinWatchSpeed && o.speed <= kMaxWatchSpeed)) {
    return InvalidArgumentError("speed " + std::to_string(o.speed) + " outside [0.1, 50]");
  }
  return Status::Ok();
}

}  // namespace

StatusOr<std::unique_ptr<WatchSession>> WatchSession::FromCheckpoint(const std::string& dir,
                                                                      int episodes, uint64_t seed,
                                                                      WatchOptions options) {
  if (episodes < 1 || episodes > kMaxWatchEpisodes) {
    return InvalidArgumentError("episodes must be in [1, " + std::to_string(kMaxWatchEpisodes) +
                                "], got " + std::to_string(episodes));
  }
  RETURN_IF_ERROR(CheckOptions(options));
  ASSIGN_OR_RETURN(actor::PolicyCheckpoint c, actor::LoadPolicyCheckpoint(dir));
  auto probe = actor::PolicyProbe::Create(c.spec, c.model, c.weights, Rng::DeriveSeed(seed, 1));
  if (!probe.ok()) return Status(probe.status().code(), dir + ": " + probe.status().message());
  nlohmann::json info = {{"source", "checkpoint"},
                         {"checkpoint", dir},
                         {"method", c.method},
                         {"iteration", c.iteration},
                         {"comm", core::CommKindName(c.model.comm)}};
  auto source = MakePolicySource(std::move(info), std::move(c), std::move(*probe), episodes, seed);
  return std::unique_ptr<WatchSession>(new WatchSession(std::move(source), options));
}

StatusOr<std::unique_ptr<WatchSession>> WatchSession::FromRun(const core::TrainerConfig& config,
                                                               const std::string& run_id,
                                                               const PolicyUpdate& first,
                                                               PolicyFeed feed, int episodes,
                                                               uint64_t seed, WatchOptions options) {
  if (episodes < 0 || episodes > kMaxWatchEpisodes) {
    return InvalidArgumentError("episodes must be in [0, " + std::to_string(kMaxWatchEpisodes) +
                                "] (0 = unlimited), got " + std::to_string(episodes));
  }
  RETURN_IF_ERROR(CheckOptions(options));
  actor::PolicyCheckpoint c;
  ASSIGN_OR_RETURN(c.spec, core::MakeEnvSpec(config.preset));
  c.preset = config.preset;
  c.method = core::MethodName(config.method);
  c.model = config.model;
  c.iteration = first.iteration;
  auto probe = actor::PolicyProbe::Create(c.spec, c.model, first.weights, Rng::DeriveSeed(seed, 1));
  if (!probe.ok()) {
    return Status(probe.status().code(), "run " + run_id + ": policy version " +
                                             std::to_string(first.version) + ": " +
                                             probe.status().message());
  }
  nlohmann::json info = {{"source", "run"},
                         {"run_id", run_id},
                         {"method", c.method},
                         {"iteration", c.iteration},
                         {"comm", core::CommKindName(c.model.comm)}};
  auto source = MakeRunSource(std::move(info), std::move(c), std::move(*probe), episodes, seed,
                              std::move(feed), first.version);
  return std::unique_ptr<WatchSession>(new WatchSession(std::move(source), options));
}

StatusOr<std::unique_ptr<WatchSession>> WatchSession::FromDemos(const std::string& file,
                                                                int max_episodes,
                                                                WatchOptions options) {
  if (max_episodes < 0) return InvalidArgumentError("episodes must be >= 0 (0 = all)");
  RETURN_IF_ERROR(CheckOptions(options));
  ASSIGN_OR_RETURN(envs::Demonstrations d, envs::ReadDemoFile(file));
  const proto::DemoHeader& h = d.header;
  core::EnvOptions env_options;
  env_options.n_fires = h.n_fires();
  env_options.max_steps = h.max_steps();
  auto spec = core::MakeEnvSpec(h.preset(), env_options);
  if (!spec.ok()) return Status(spec.status().code(), file + ": " + spec.status().message());
  const Status fits = envs::CheckDemoHeaderMatchesSpec(h, **spec);
  if (!fits.ok()) return Status(fits.code(), file + ": " + fits.message());
  if (d.episodes.empty()) return InvalidArgumentError(file + ": holds no episodes");
  int episodes = static_cast<int>(std::min<size_t>(d.episodes.size(), kMaxWatchEpisodes));
  if (max_episodes > 0) episodes = std::min(episodes, max_episodes);
  auto source = MakeDemoSource(file, *spec, std::move(d), episodes);
  return std::unique_ptr<WatchSession>(new WatchSession(std::move(source), options));
}

WatchSession::WatchSession(std::unique_ptr<Source> source, WatchOptions options)
    : source_(std::move(source)),
      spec_(*source_->spec()),
      env_(envs::MakeEnv(source_->spec())),
      view_(spec_),
      playing_(options.playing),
      speed_(options.speed),
      rewards_(spec_.num_agents()) {
  BeginEpisode(0);
  next_step_ = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                  std::chrono::duration<double>(Interval()));
  player_ = std::thread([this] { PlayLoop(); });
}

WatchSession::~WatchSession() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stopping_ = true;
  }
  cv_.notify_all();
  player_.join();
}

bool WatchSession::finished() const {
  std::lock_guard<std::mutex> lock(mu_);
  return finished_;
}

Status WatchSession::error() const {
  std::lock_guard<std::mutex> lock(mu_);
  return error_.empty() ? Status::Ok() : FailedPreconditionError(error_);
}

void WatchSession::Report(const std::string& mismatch) {
  if (mismatch.empty() || !error_.empty()) return;
  error_ = mismatch;
  LOG_WARN("watch: {}", mismatch);
}

void WatchSession::BeginEpisode(int episode) {
  episode_ = episode;
  episode_over_ = false;
  env_->Reset(source_->EpisodeSeed(episode));
  view_.Reset(*env_);
  actions_.assign(spec_.num_agents(), -1);
  messages_.assign(spec_.num_agents(), -1);
  attention_.clear();
  message_vectors_.clear();
  std::string mismatch;
  source_->BeginEpisode(*env_, episode, &mismatch);
  Report(mismatch);
}

void WatchSession::EndEpisode(bool won) {
  results_.push_back({episode_, won, env_->t(), view_.Score(*env_, won)});
  if (results_.size() > kShownEpisodes) results_.erase(results_.begin());
  steps_to_win_sum_ += won ? env_->t() : spec_.max_steps;
  ++episodes_done_;
  episode_over_ = true;
  if (source_->episodes() > 0 && episode_ + 1 >= source_->episodes()) {
    finished_ = true;
    playing_ = false;
  }
}

void WatchSession::Advance() {
  if (finished_) return;
  ++version_;
  if (episode_over_) {
    BeginEpisode(episode_ + 1);
    return;
  }
  if (!source_->HasStep(episode_, env_->t())) {
    Report("episode " + std::to_string(episode_) + ": the source has no step " +
           std::to_string(env_->t()) + " but the env goes on");
    EndEpisode(false);
    return;
  }
  TakeStep();
}

void WatchSession::TakeStep() {
  std::string mismatch;
  actor::ProbeStep step = source_->Decide(*env_, episode_, &mismatch);
  Report(mismatch);
  view_.BeforeStep(*env_, step.actions.data());
  const envs::StepResult result = env_->Step(step.actions.data(), rewards_.data());
  view_.AfterStep(*env_);
  mismatch.clear();
  source_->Stepped(*env_, episode_, step, result, &mismatch);
  Report(mismatch);
  actions_ = step.actions;
  if (!step.messages.empty()) messages_ = step.messages;
  attention_ = std::move(step.attention);
  message_vectors_ = std::move(step.message_vectors);
  if (result.done) EndEpisode(result.won);
}

void WatchSession::PlayLoop() {
  std::unique_lock<std::mutex> lock(mu_);
  while (!stopping_) {
    if (!playing_) {
      cv_.wait(lock);
      continue;
    }
    const Clock::time_point now = Clock::now();
    if (now < next_step_) {
      cv_.wait_until(lock, next_step_);
      continue;
    }
    try {
      Advance();
    } catch (const std::exception& e) {  // a source failed: the replay ends, the page says why
      error_ = std::string("the replay stopped: ") + e.what();
      LOG_WARN("watch: {}", error_);
      finished_ = true;
      playing_ = false;
      continue;
    }
    next_step_ += std::chrono::duration_cast<Clock::duration>(
        std::chrono::duration<double>(Interval()));
    if (next_step_ < now) next_step_ = now;  // fell behind: no burst of catch-up steps
  }
}

Reply WatchSession::Post(const std::string& verb, const nlohmann::json& body) {
  if (verb != "control") return Reply::Error(404, "unknown request /api/" + verb + " in watch mode");
  Reply reply;
  {
    std::lock_guard<std::mutex> lock(mu_);
    reply = Control(body);
  }
  cv_.notify_all();
  return reply;
}

Reply WatchSession::Control(const nlohmann::json& body) {
  auto it = body.find("command");
  if (it == body.end() || !it->is_string()) {
    return Reply::Error(400, "missing field \"command\" (play, pause, step or speed)");
  }
  const std::string command = it->get<std::string>();
  const auto restart_clock = [this] {
    next_step_ = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                    std::chrono::duration<double>(Interval()));
  };
  if (command == "pause") {
    playing_ = false;
  } else if (command == "play" || command == "step") {
    if (finished_) return Reply::Error(409, "every episode has been played");
    playing_ = command == "play";
    if (playing_) restart_clock();
    if (command == "step") Advance();
  } else if (command == "speed") {
    auto v = body.find("value");
    if (v == body.end() || !v->is_number()) {
      return Reply::Error(400, "command \"speed\" needs a number \"value\" in [0.1, 50]");
    }
    const double speed = v->get<double>();
    if (!(speed >= kMinWatchSpeed && speed <= kMaxWatchSpeed)) {
      return Reply::Error(400, "speed " + v->dump() + " outside [0.1, 50]");
    }
    speed_ = speed;
    restart_clock();
  } else {
    return Reply::Error(400, "unknown command \"" + command + "\" (play, pause, step or speed)");
  }
  ++version_;
  return Reply::Ok({{"ok", true}, {"step", env_->t()}, {"episode", episode_}});
}

nlohmann::json WatchSession::RobotsJson() const {
  std::vector<int32_t> last;  // the message each robot sent in the step just taken
  if (source_->with_comm()) {
    for (int32_t m : messages_) last.push_back(std::max(m, 0));
  }
  return ui::RobotsJson(*env_, actions_.data(), last.empty() ? nullptr : messages_.data(),
                        last.empty() ? nullptr : last.data());
}

nlohmann::json WatchSession::EpisodesJson() const {
  nlohmann::json rounds = nlohmann::json::array();
  for (const EpisodeResult& r : results_) {
    rounds.push_back(RoundRowJson(r.episode, r.won, r.steps, r.score, spec_.max_steps));
  }
  return rounds;
}

// The watch-mode fields. steps_to_win_so_far: the evaluation metric (§2.8, actor/evaluator.h)
// over the finished episodes, a lost episode counting the cap; null before the first ends.
nlohmann::json WatchSession::WatchJson() const {
  nlohmann::json so_far = nullptr;
  if (episodes_done_ > 0) so_far = steps_to_win_sum_ / static_cast<double>(episodes_done_);
  nlohmann::json w = {{"playing", playing_},
                      {"speed", speed_},
                      {"episode", episode_},
                      {"episodes_total", source_->episodes()},
                      {"steps_to_win_so_far", so_far},
                      {"attention", Matrix(attention_)},
                      {"message_vectors", Matrix(message_vectors_)},
                      {"error", error_.empty() ? nlohmann::json(nullptr) : nlohmann::json(error_)}};
  w.update(source_->Info());
  return w;
}

nlohmann::json WatchSession::State() {
  std::lock_guard<std::mutex> lock(mu_);
  nlohmann::json s = PageStateHeader("watch", version_, spec_, source_->with_comm());
  s.update({{"tick_seconds", Interval()},
            {"reveal", true},
            {"status", finished_ ? "finished" : "playing"},
            {"round", episode_},
            {"rounds_total", source_->episodes()},
            {"step", env_->t()},
            {"robots", RobotsJson()},
            {"rounds", EpisodesJson()}});
  s.update(view_.Json(*env_, /*reveal=*/true));
  s["last_round"] = results_.empty() ? nlohmann::json(nullptr) : s["rounds"].back();
  s.update(WatchJson());
  return s;
}

}  // namespace mixture::ui
