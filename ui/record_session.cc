#include "ui/record_session.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>

#include "common/logging.h"
#include "common/rng.h"
#include "envs/demos/demo_io.h"
#include "envs/predator_prey.h"

namespace mixture::ui {
namespace {

double NowSeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

const char* PhaseName(int phase) {
  static const char* kNames[] = {"ready", "playing", "round_over", "finished"};
  return kNames[phase];
}

// The integer field `name` of a request body, or an error naming it.
StatusOr<int> IntField(const nlohmann::json& body, const char* name) {
  auto it = body.find(name);
  if (it == body.end()) return InvalidArgumentError(std::string("missing field \"") + name + "\"");
  if (!it->is_number_integer()) {
    return InvalidArgumentError(std::string("field \"") + name + "\" must be an integer");
  }
  const int64_t v = it->get<int64_t>();
  if (v < INT32_MIN || v > INT32_MAX) {
    return InvalidArgumentError(std::string("field \"") + name + "\" is out of range");
  }
  return static_cast<int>(v);
}

// Reads an existing output file whose header must fit the options.
Status LoadExisting(const RecordOptions& o, const proto::DemoHeader& expected,
                    std::vector<proto::DemoEpisode>* episodes) {
  if (!std::filesystem::exists(o.out)) return Status::Ok();
  ASSIGN_OR_RETURN(envs::Demonstrations d, envs::ReadDemoFile(o.out, o.spec.get()));
  const proto::DemoHeader& h = d.header;
  if (h.source() != proto::DEMO_SOURCE_HUMAN) {
    return InvalidArgumentError(o.out + ": holds " + proto::DemoSource_Name(h.source()) +
                                " demonstrations; --out must be a new file or a human one");
  }
  if (h.with_comm() != expected.with_comm()) {
    return InvalidArgumentError(o.out + ": recorded " + (h.with_comm() ? "with" : "without") +
                                " comm; --with-comm must match");
  }
  if (h.seed() != expected.seed() || h.max_steps() != expected.max_steps() ||
      h.n_fires() != expected.n_fires()) {
    return InvalidArgumentError(o.out + ": recorded with --seed " + std::to_string(h.seed()) +
                                ", cap " + std::to_string(h.max_steps()) +
                                "; append with the same settings or choose a new --out");
  }
  if (h.participant() != expected.participant() || h.condition() != expected.condition() ||
      h.level() != expected.level()) {
    return InvalidArgumentError(o.out + ": belongs to another participant, condition or level");
  }
  *episodes = std::move(d.episodes);
  return Status::Ok();
}

}  // namespace

StatusOr<std::unique_ptr<RecordSession>> RecordSession::Create(RecordOptions o) {
  if (!o.spec) return InvalidArgumentError("--env is required");
  if (o.out.empty()) return InvalidArgumentError("--out is required");
  if (!std::isfinite(o.tick_seconds) || o.tick_seconds < 0 || o.tick_seconds > kMaxTickSeconds) {
    return InvalidArgumentError("--tick-seconds must be in [0, " +
                                std::to_string(static_cast<int>(kMaxTickSeconds)) + "]");
  }
  if (o.tick_seconds > 0 && o.tick_seconds < 0.05) {
    return InvalidArgumentError("--tick-seconds must be 0 (no tick) or >= 0.05");
  }
  if (o.episodes < 0 || o.episodes > kMaxEpisodes) {
    return InvalidArgumentError("--episodes must be in [0, " + std::to_string(kMaxEpisodes) + "]");
  }
  if (!std::isfinite(o.absent_seconds) || o.absent_seconds > 3600) {
    return InvalidArgumentError("the absence window must be < 0 (default), 0 (never away) or up to 3600 s");
  }
  if (std::filesystem::is_directory(o.out)) return InvalidArgumentError(o.out + ": is a directory");
  std::unique_ptr<RecordSession> s(new RecordSession(std::move(o)));
  RETURN_IF_ERROR(LoadExisting(s->o_, s->header_, &s->episodes_));
  s->first_round_ = s->round_ = static_cast<int64_t>(s->episodes_.size());
  s->BeginRound();
  if (s->o_.tick_seconds > 0) s->ticker_ = std::thread([p = s.get()] { p->TickLoop(); });
  return s;
}

RecordSession::RecordSession(RecordOptions options)
    : o_(std::move(options)), spec_(*o_.spec), env_(envs::MakeEnv(o_.spec)), view_(spec_) {
  header_ = envs::MakeDemoHeader(spec_, proto::DEMO_SOURCE_HUMAN, "record", o_.seed,
                                 o_.with_comm ? core::kCommSize : 0);
  header_.set_participant(o_.participant);
  header_.set_condition(o_.condition);
  header_.set_level(o_.level);
  absent_seconds_ = o_.absent_seconds >= 0 ? o_.absent_seconds
                    : o_.tick_seconds > 0  ? std::clamp(o_.tick_seconds / 2, 0.5, 2.0)
                                           : 2.0;
}

RecordSession::~RecordSession() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stopping_ = true;
  }
  tick_cv_.notify_all();
  if (ticker_.joinable()) ticker_.join();
}

int64_t RecordSession::rounds_recorded() const {
  std::lock_guard<std::mutex> lock(mu_);
  return static_cast<int64_t>(episodes_.size());
}

void RecordSession::NoteContact() {
  std::lock_guard<std::mutex> lock(mu_);
  Touch(NowSeconds());
}

void RecordSession::Touch(double now) {
  const double gap = now - last_contact_;
  last_contact_ = now;
  if (phase_ != Phase::kPlaying) return;
  if (!paused_ && (absent_seconds_ == 0 || gap <= absent_seconds_)) return;
  // Away for `gap` seconds: not the demonstrator's time on this step.
  const double away = std::min(gap, now - step_started_);
  step_started_ += away;
  step_away_ += away;
  round_away_ += away;
  ++round_pauses_;
  if (o_.tick_seconds > 0) next_tick_ = std::max(next_tick_, now + o_.tick_seconds);
  if (paused_) LOG_INFO("record: the page is back after {:.1f} s away; the round goes on", away);
  paused_ = false;
  ++version_;
  tick_cv_.notify_all();
}

Status RecordSession::write_status() const {
  std::lock_guard<std::mutex> lock(mu_);
  return write_status_;
}

void RecordSession::BeginRound() {
  env_->Reset(Rng::DeriveSeed(o_.seed, static_cast<uint64_t>(round_)));
  view_.Reset(*env_);
  current_ = proto::DemoEpisode();
  const int n = spec_.num_agents();
  actions_.assign(n, -1);
  messages_.assign(n, -1);
  last_messages_.assign(n, 0);
  choice_at_.assign(n, -1);
  message_choice_at_.assign(n, -1);
  step_away_ = round_away_ = 0;
  round_pauses_ = 0;
  paused_ = false;
  phase_ = Phase::kReady;
  ++version_;
}

void RecordSession::StepTeam() {
  const int n = spec_.num_agents();
  const double now = NowSeconds();
  std::vector<int32_t> acts(n);
  for (int i = 0; i < n; ++i) acts[i] = actions_[i] >= 0 ? actions_[i] : envs::kStay;
  const int64_t obs_at = current_.obs_size();
  current_.mutable_obs()->Resize(static_cast<int>(obs_at + spec_.total_obs_size), 0.0f);
  env_->Observe(current_.mutable_obs()->mutable_data() + obs_at);
  for (int i = 0; i < n; ++i) current_.add_actions(acts[i]);
  if (o_.with_comm) {
    for (int i = 0; i < n; ++i) {
      const int32_t m = messages_[i] >= 0 ? messages_[i] : last_messages_[i];
      current_.add_messages(m);
      last_messages_[i] = m;
    }
  }
  current_.add_step_seconds(static_cast<float>(now - step_started_));
  current_.add_away_seconds(static_cast<float>(step_away_));
  for (int i = 0; i < n; ++i) current_.add_choice_seconds(choice_at_[i]);
  if (o_.with_comm) {
    for (int i = 0; i < n; ++i) current_.add_message_choice_seconds(message_choice_at_[i]);
  }
  current_.set_length(current_.length() + 1);
  view_.BeforeStep(*env_, acts.data());
  std::vector<float> rewards(n);
  const envs::StepResult r = env_->Step(acts.data(), rewards.data());
  view_.AfterStep(*env_);
  actions_.assign(n, -1);
  messages_.assign(n, -1);
  choice_at_.assign(n, -1);
  message_choice_at_.assign(n, -1);
  step_away_ = 0;
  step_started_ = now;
  next_tick_ = now + o_.tick_seconds;
  ++version_;
  if (r.done) EndRound(r.won);
}

void RecordSession::EndRound(bool won) {
  current_.set_won(won);
  results_.push_back({round_, won, current_.length(), view_.Score(*env_, won)});
  episodes_.push_back(current_);
  write_status_ = envs::WriteDemoFile(o_.out, header_, episodes_);
  if (!write_status_.ok()) {
    episodes_.pop_back();  // the file still holds the earlier rounds
  } else {
    unpublished_ = true;
  }
  phase_ = Phase::kRoundOver;
  ++version_;
}

void RecordSession::TickLoop() {
  std::unique_lock<std::mutex> lock(mu_);
  while (!stopping_) {
    if (phase_ != Phase::kPlaying) {
      tick_cv_.wait_for(lock, std::chrono::milliseconds(100));
      continue;
    }
    const double now = NowSeconds(), wait = next_tick_ - now;
    if (wait > 0 || paused_) {
      tick_cv_.wait_for(lock, std::chrono::duration<double>(paused_ ? 0.1 : wait));
      continue;
    }
    if (absent_seconds_ > 0 && now - last_contact_ > absent_seconds_) {
      // Nobody is there to choose: the round waits (never a step of "stay" for the absence).
      paused_ = true;
      ++version_;
      LOG_INFO("record: no request from the page for {:.1f} s; the round pauses", now - last_contact_);
      continue;
    }
    try {
      StepTeam();
      if (unpublished_ && o_.on_episode) {
        unpublished_ = false;
        const proto::DemoEpisode episode = episodes_.back();
        lock.unlock();
        o_.on_episode(episode);
        lock.lock();
      }
    } catch (const std::exception& e) {  // no exception leaves the thread: the page shows it
      if (!lock.owns_lock()) lock.lock();
      write_status_ = InternalError(std::string("the step clock stopped: ") + e.what());
      LOG_ERROR("record: {}", write_status_.message());
      return;
    }
  }
}

Reply RecordSession::Start() {
  if (phase_ != Phase::kReady) {
    return Reply::Error(409, std::string("the round is ") + PhaseName(static_cast<int>(phase_)) +
                                 ", not ready");
  }
  phase_ = Phase::kPlaying;
  step_started_ = last_contact_ = NowSeconds();
  next_tick_ = step_started_ + o_.tick_seconds;
  ++version_;
  tick_cv_.notify_all();
  return Reply::Ok(nlohmann::json{{"ok", true}});
}

Reply RecordSession::Choose(const nlohmann::json& body, bool message) {
  if (message && !o_.with_comm) return Reply::Error(409, "messages are off in this round (no --with-comm)");
  if (phase_ != Phase::kPlaying) {
    return Reply::Error(409, std::string("the round is ") + PhaseName(static_cast<int>(phase_)) +
                                 ", not playing");
  }
  auto robot = IntField(body, "robot");
  if (!robot.ok()) return Reply::Error(400, robot.status().message());
  const int n = spec_.num_agents();
  if (*robot < 0 || *robot >= n) {
    return Reply::Error(400, "unknown robot " + std::to_string(*robot) + " (the team has " +
                                 std::to_string(n) + ")");
  }
  const char* field = message ? "message" : "action";
  auto value = IntField(body, field);
  if (!value.ok()) return Reply::Error(400, value.status().message());
  const int limit = message ? core::kCommSize : spec_.num_actions(*robot);
  if (*value < 0 || *value >= limit) {
    return Reply::Error(400, std::string(field) + " " + std::to_string(*value) + " outside [0, " +
                                 std::to_string(limit) + ") for " + spec_.agent_ids[*robot]);
  }
  (message ? messages_ : actions_)[*robot] = *value;
  (message ? message_choice_at_ : choice_at_)[*robot] = static_cast<float>(NowSeconds() - step_started_);
  ++version_;
  bool all = true;
  for (int i = 0; i < n; ++i) {
    all = all && actions_[i] >= 0 && (!o_.with_comm || messages_[i] >= 0);
  }
  if (all && o_.tick_seconds == 0) StepTeam();
  return Reply::Ok(nlohmann::json{{"ok", true}, {"step", env_->t()}});
}

Reply RecordSession::Next() {
  if (phase_ != Phase::kRoundOver) {
    return Reply::Error(409, std::string("the round is ") + PhaseName(static_cast<int>(phase_)) +
                                 ", not over");
  }
  if (!write_status_.ok()) {  // the same round again once the disk is back
    BeginRound();
    return Reply::Ok(nlohmann::json{{"ok", true}});
  }
  ++round_;
  if (o_.episodes > 0 && round_ - first_round_ >= o_.episodes) {
    phase_ = Phase::kFinished;
    ++version_;
  } else {
    BeginRound();
  }
  return Reply::Ok(nlohmann::json{{"ok", true}});
}

Reply RecordSession::Post(const std::string& verb, const nlohmann::json& body) {
  std::unique_lock<std::mutex> lock(mu_);
  Touch(NowSeconds());
  Reply reply;
  if (verb == "start") {
    reply = Start();
  } else if (verb == "action") {
    reply = Choose(body, false);
  } else if (verb == "message") {
    reply = Choose(body, true);
  } else if (verb == "next") {
    reply = Next();
  } else {
    return Reply::Error(404, "unknown request /api/" + verb);
  }
  if (unpublished_ && o_.on_episode) {
    unpublished_ = false;
    const proto::DemoEpisode episode = episodes_.back();
    lock.unlock();
    o_.on_episode(episode);
  }
  return reply;
}

nlohmann::json RecordSession::RoundsJson() const {
  nlohmann::json rounds = nlohmann::json::array();
  for (const RoundResult& r : results_) {
    rounds.push_back(RoundRowJson(r.round, r.won, r.steps, r.score, spec_.max_steps));
  }
  return rounds;
}

nlohmann::json RecordSession::State() {
  std::lock_guard<std::mutex> lock(mu_);
  Touch(NowSeconds());
  nlohmann::json s = PageStateHeader("record", version_, spec_, o_.with_comm);
  s.update({{"tick_seconds", o_.tick_seconds},
            {"reveal", o_.reveal},
            {"status", PhaseName(static_cast<int>(phase_))},
            {"round", round_ - first_round_},
            {"rounds_total", o_.episodes},
            {"file_rounds", static_cast<int64_t>(episodes_.size())},
            {"step", env_->t()},
            {"robots", RobotsJson(*env_, actions_.data(), o_.with_comm ? messages_.data() : nullptr,
                                  o_.with_comm ? last_messages_.data() : nullptr)},
            {"rounds", RoundsJson()},
            {"write_error", write_status_.ok() ? "" : write_status_.message()},
            {"away_seconds", round_away_},
            {"pauses", round_pauses_}});
  s.update(view_.Json(*env_, o_.reveal));
  const nlohmann::json rounds = s["rounds"];
  s["last_round"] = rounds.empty() ? nlohmann::json(nullptr) : rounds.back();
  if (phase_ == Phase::kPlaying && o_.tick_seconds > 0) {
    s["next_tick_seconds"] = std::max(0.0, next_tick_ - NowSeconds());
  }
  return s;
}

}  // namespace mixture::ui
