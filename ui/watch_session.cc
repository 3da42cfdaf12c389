#include "ui/watch_session.h"

#include <cctype>
#include <cmath>

#include "common/logging.h"
#include "common/rng.h"
#include "envs/demo_io.h"
#include "envs/predator_prey.h"
#include "envs/vector_env.h"
#include "learner/policy_probe.h"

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

// "heuristic", "human" or "unknown".
std::string SourceName(proto::DemoSource source) {
  std::string name = proto::DemoSource_Name(source);
  name = name.substr(name.rfind('_') + 1);
  for (char& ch : name) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  return name;
}

Status CheckOptions(const WatchOptions& o) {
  if (!(o.speed >= kMinWatchSpeed && o.speed <= kMaxWatchSpeed)) {
    return InvalidArgumentError("speed " + std::to_string(o.speed) + " outside [0.1, 50]");
  }
  return Status::Ok();
}

}  // namespace

// Where the episodes come from: it chooses each team step of episode `episode` in `env` (the
// env the page shows) and keeps its own state in step with it. Mismatches are one-line
// strings (empty = none). Called with the session's lock held.
class WatchSession::Source {
 public:
  virtual ~Source() = default;
  virtual std::shared_ptr<const envs::EnvSpec> spec() const = 0;
  virtual nlohmann::json Info() const = 0;  // "source" and what names it
  virtual int episodes() const = 0;
  virtual bool with_comm() const = 0;
  virtual uint64_t EpisodeSeed(int episode) const = 0;
  virtual void BeginEpisode(const envs::Env& env, int episode, std::string* mismatch) = 0;
  // False when the source has no step left at env.t() (a demo episode's recorded end).
  virtual bool HasStep(int /*episode*/, int /*t*/) const { return true; }
  virtual learner::ProbeStep Decide(const envs::Env& env, int episode, std::string* mismatch) = 0;
  virtual void Stepped(const envs::Env& env, int episode, const learner::ProbeStep& step,
                       const envs::StepResult& result, std::string* mismatch) = 0;
};

namespace {

// A checkpoint's (or a run's) policy in a one-env VectorEnv (which builds the comm
// observations); the page's env plays the same seeds and actions alongside and must stay in
// step with it. With a feed, the newest weights are taken at every episode start.
class PolicySource : public WatchSession::Source {
 public:
  PolicySource(nlohmann::json info, learner::PolicyCheckpoint c,
               std::unique_ptr<learner::PolicyProbe> probe, int episodes, uint64_t seed)
      : info_(std::move(info)),
        checkpoint_(std::move(c)),
        probe_(std::move(probe)),
        episodes_(episodes),
        seed_(seed),
        venv_(checkpoint_.spec, 1, seed, checkpoint_.model.comm_size) {}
  void Follow(PolicyFeed feed, int64_t version) {
    feed_ = std::move(feed);
    info_["policy_version"] = version;
  }

  std::shared_ptr<const envs::EnvSpec> spec() const override { return checkpoint_.spec; }
  nlohmann::json Info() const override { return info_; }
  int episodes() const override { return episodes_; }
  bool with_comm() const override { return checkpoint_.model.comm_size > 0; }
  uint64_t EpisodeSeed(int episode) const override {
    return Rng::DeriveSeed(Rng::DeriveSeed(seed_, 0), episode);
  }
  void BeginEpisode(const envs::Env& env, int episode, std::string* mismatch) override {
    PolicyUpdate update;
    if (feed_ && feed_(&update)) Refresh(update, mismatch);
    probe_->Reset();
    InStep(env, episode, mismatch);
  }
  learner::ProbeStep Decide(const envs::Env&, int, std::string*) override {
    return probe_->Step(venv_.observations());
  }
  void Stepped(const envs::Env& env, int episode, const learner::ProbeStep& step,
               const envs::StepResult& result, std::string* mismatch) override {
    venv_.Step(step.actions.data(), with_comm() ? step.messages.data() : nullptr);
    if ((venv_.dones()[0] != 0) != result.done) {
      *mismatch = "episode " + std::to_string(episode) + " step " + std::to_string(env.t()) +
                  ": the policy's env and the shown env disagree on the episode's end";
    } else if (!result.done) {
      InStep(env, episode, mismatch);
    }
  }

 private:
  void Refresh(const PolicyUpdate& update, std::string* mismatch) {
    const Status st = probe_->SetWeights(update.weights);
    if (!st.ok()) {
      *mismatch = "policy version " + std::to_string(update.version) + ": " + st.message();
      return;
    }
    info_["policy_version"] = update.version;
    info_["iteration"] = update.iteration;
  }
  void InStep(const envs::Env& env, int episode, std::string* mismatch) const {
    if (venv_.env(0).agent_pos() == env.agent_pos()) return;
    *mismatch = "episode " + std::to_string(episode) + " step " + std::to_string(env.t()) +
                ": the policy's env and the shown env disagree on the robots' cells";
  }

  nlohmann::json info_;
  learner::PolicyCheckpoint checkpoint_;
  std::unique_ptr<learner::PolicyProbe> probe_;
  int episodes_;
  uint64_t seed_;
  envs::VectorEnv venv_;
  PolicyFeed feed_;
};

// A demo file's episodes, replayed by their actions from the seeds they were recorded with.
class DemoSource : public WatchSession::Source {
 public:
  DemoSource(std::string file, std::shared_ptr<const envs::EnvSpec> spec, envs::Demonstrations d,
             int episodes)
      : file_(std::move(file)),
        spec_(std::move(spec)),
        demos_(std::move(d)),
        episodes_(episodes),
        obs_(spec_->total_obs_size) {}

  std::shared_ptr<const envs::EnvSpec> spec() const override { return spec_; }
  nlohmann::json Info() const override {
    const proto::DemoHeader& h = demos_.header;
    return {{"source", "demos"},
            {"demos", file_},
            {"generator", h.generator()},
            {"demo_source", SourceName(h.source())}};
  }
  int episodes() const override { return episodes_; }
  bool with_comm() const override { return demos_.header.with_comm(); }
  uint64_t EpisodeSeed(int episode) const override {
    return Rng::DeriveSeed(demos_.header.seed(), episode);
  }
  void BeginEpisode(const envs::Env&, int, std::string*) override {}
  bool HasStep(int episode, int t) const override {
    return t < demos_.episodes[episode].length();
  }
  learner::ProbeStep Decide(const envs::Env& env, int episode, std::string* mismatch) override {
    const proto::DemoEpisode& e = demos_.episodes[episode];
    const int t = env.t(), n = spec_->num_agents();
    CheckObservation(env, episode, mismatch);
    learner::ProbeStep step;
    step.actions.assign(e.actions().begin() + t * n, e.actions().begin() + (t + 1) * n);
    if (with_comm()) {
      step.messages.assign(e.messages().begin() + t * n, e.messages().begin() + (t + 1) * n);
    }
    return step;
  }
  void Stepped(const envs::Env& env, int episode, const learner::ProbeStep&,
               const envs::StepResult& result, std::string* mismatch) override {
    const proto::DemoEpisode& e = demos_.episodes[episode];
    const std::string at = file_ + ": episode " + std::to_string(episode) + ": ";
    if (result.done && env.t() < e.length()) {
      *mismatch = at + "the env ended after " + std::to_string(env.t()) + " steps, the recording after " +
                  std::to_string(e.length());
    } else if (result.done && result.won != e.won()) {
      *mismatch = at + (result.won ? "the env says won, the recording lost"
                                   : "the env says lost, the recording won");
    } else if (!result.done && env.t() == e.length()) {
      *mismatch = at + "the recording ended after " + std::to_string(e.length()) +
                  " steps, the env goes on";
    }
  }

 private:
  // The env's observation at step t against the recorded one: the first differing agent.
  void CheckObservation(const envs::Env& env, int episode, std::string* mismatch) {
    const proto::DemoEpisode& e = demos_.episodes[episode];
    const int t = env.t(), f = spec_->total_obs_size;
    env.Observe(obs_.data());
    const float* recorded = e.obs().data() + static_cast<size_t>(t) * f;
    for (int i = 0; i < spec_->num_agents(); ++i) {
      const int at = spec_->obs_offset[i];
      for (int k = 0; k < spec_->obs_size(i); ++k) {
        if (obs_[at + k] == recorded[at + k]) continue;
        *mismatch = file_ + ": episode " + std::to_string(episode) + " step " + std::to_string(t) +
                    ": " + spec_->agent_ids[i] +
                    "'s recorded observation differs from the env's (not replayable from seed " +
                    std::to_string(demos_.header.seed()) + ")";
        return;
      }
    }
  }

  std::string file_;
  std::shared_ptr<const envs::EnvSpec> spec_;
  envs::Demonstrations demos_;
  int episodes_;
  std::vector<float> obs_;
};

}  // namespace

StatusOr<std::unique_ptr<WatchSession>> WatchSession::FromCheckpoint(const std::string& dir,
                                                                      int episodes, uint64_t seed,
                                                                      WatchOptions options) {
  if (episodes < 1 || episodes > kMaxWatchEpisodes) {
    return InvalidArgumentError("episodes must be in [1, " + std::to_string(kMaxWatchEpisodes) +
                                "], got " + std::to_string(episodes));
  }
  RETURN_IF_ERROR(CheckOptions(options));
  ASSIGN_OR_RETURN(learner::PolicyCheckpoint c, learner::LoadPolicyCheckpoint(dir));
  auto probe = learner::PolicyProbe::Create(c.spec, c.model, c.weights, Rng::DeriveSeed(seed, 1));
  if (!probe.ok()) return Status(probe.status().code(), dir + ": " + probe.status().message());
  nlohmann::json info = {{"source", "checkpoint"},
                         {"checkpoint", dir},
                         {"method", c.method},
                         {"iteration", c.iteration},
                         {"comm", learner::CommKindName(c.model.comm)}};
  auto source = std::make_unique<PolicySource>(std::move(info), std::move(c), std::move(*probe),
                                               episodes, seed);
  return std::unique_ptr<WatchSession>(new WatchSession(std::move(source), options));
}

StatusOr<std::unique_ptr<WatchSession>> WatchSession::FromRun(const learner::TrainerConfig& config,
                                                               const std::string& run_id,
                                                               const PolicyUpdate& first,
                                                               PolicyFeed feed, int episodes,
                                                               uint64_t seed, WatchOptions options) {
  if (episodes < 0 || episodes > kMaxWatchEpisodes) {
    return InvalidArgumentError("episodes must be in [0, " + std::to_string(kMaxWatchEpisodes) +
                                "] (0 = unlimited), got " + std::to_string(episodes));
  }
  RETURN_IF_ERROR(CheckOptions(options));
  learner::PolicyCheckpoint c;
  ASSIGN_OR_RETURN(c.spec, envs::MakeEnvSpec(config.preset));
  c.preset = config.preset;
  c.method = learner::MethodName(config.method);
  c.model = config.model;
  c.iteration = first.iteration;
  auto probe = learner::PolicyProbe::Create(c.spec, c.model, first.weights, Rng::DeriveSeed(seed, 1));
  if (!probe.ok()) {
    return Status(probe.status().code(), "run " + run_id + ": policy version " +
                                             std::to_string(first.version) + ": " +
                                             probe.status().message());
  }
  nlohmann::json info = {{"source", "run"},
                         {"run_id", run_id},
                         {"method", c.method},
                         {"iteration", c.iteration},
                         {"comm", learner::CommKindName(c.model.comm)}};
  auto source = std::make_unique<PolicySource>(std::move(info), std::move(c), std::move(*probe),
                                               episodes, seed);
  source->Follow(std::move(feed), first.version);
  return std::unique_ptr<WatchSession>(new WatchSession(std::move(source), options));
}

StatusOr<std::unique_ptr<WatchSession>> WatchSession::FromDemos(const std::string& file,
                                                                int max_episodes,
                                                                WatchOptions options) {
  if (max_episodes < 0) return InvalidArgumentError("episodes must be >= 0 (0 = all)");
  RETURN_IF_ERROR(CheckOptions(options));
  ASSIGN_OR_RETURN(envs::Demonstrations d, envs::ReadDemoFile(file));
  const proto::DemoHeader& h = d.header;
  envs::EnvOptions env_options;
  env_options.n_fires = h.n_fires();
  env_options.max_steps = h.max_steps();
  auto spec = envs::MakeEnvSpec(h.preset(), env_options);
  if (!spec.ok()) return Status(spec.status().code(), file + ": " + spec.status().message());
  const Status fits = envs::CheckDemoHeaderMatchesSpec(h, **spec);
  if (!fits.ok()) return Status(fits.code(), file + ": " + fits.message());
  if (d.episodes.empty()) return InvalidArgumentError(file + ": holds no episodes");
  int episodes = static_cast<int>(std::min<size_t>(d.episodes.size(), kMaxWatchEpisodes));
  if (max_episodes > 0) episodes = std::min(episodes, max_episodes);
  auto source = std::make_unique<DemoSource>(file, *spec, std::move(d), episodes);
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
  learner::ProbeStep step = source_->Decide(*env_, episode_, &mismatch);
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
    Advance();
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

// The watch-mode fields. steps_to_win_so_far: the evaluation metric (§2.8, learner/evaluator.h)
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
