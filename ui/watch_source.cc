#include "ui/watch_source.h"

#include <cctype>
#include <utility>

#include "common/rng.h"
#include "envs/vector_env.h"

namespace mixture::ui {
namespace {

// "heuristic", "human" or "unknown".
std::string SourceName(proto::DemoSource source) {
  std::string name = proto::DemoSource_Name(source);
  name = name.substr(name.rfind('_') + 1);
  for (char& ch : name) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  return name;
}

// A checkpoint's (or a run's) policy in a one-env VectorEnv (which builds the comm
// observations); the page's env plays the same seeds and actions alongside and must stay in
// step with it. With a feed, the newest weights are taken at every episode start.
class PolicySource : public WatchSession::Source {
 public:
  PolicySource(nlohmann::json info, actor::PolicyCheckpoint c,
               std::unique_ptr<actor::PolicyProbe> probe, int episodes, uint64_t seed)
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

  std::shared_ptr<const core::EnvSpec> spec() const override { return checkpoint_.spec; }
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
  actor::ProbeStep Decide(const envs::Env&, int, std::string*) override {
    return probe_->Step(venv_.observations());
  }
  void Stepped(const envs::Env& env, int episode, const actor::ProbeStep& step,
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
  actor::PolicyCheckpoint checkpoint_;
  std::unique_ptr<actor::PolicyProbe> probe_;
  int episodes_;
  uint64_t seed_;
  envs::VectorEnv venv_;
  PolicyFeed feed_;
};

// A demo file's episodes, replayed by their actions from the seeds they were recorded with.
class DemoSource : public WatchSession::Source {
 public:
  DemoSource(std::string file, std::shared_ptr<const core::EnvSpec> spec, envs::Demonstrations d,
             int episodes)
      : file_(std::move(file)),
        spec_(std::move(spec)),
        demos_(std::move(d)),
        episodes_(episodes),
        obs_(spec_->total_obs_size) {}

  std::shared_ptr<const core::EnvSpec> spec() const override { return spec_; }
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
  actor::ProbeStep Decide(const envs::Env& env, int episode, std::string* mismatch) override {
    const proto::DemoEpisode& e = demos_.episodes[episode];
    const int t = env.t(), n = spec_->num_agents();
    CheckObservation(env, episode, mismatch);
    actor::ProbeStep step;
    step.actions.assign(e.actions().begin() + t * n, e.actions().begin() + (t + 1) * n);
    if (with_comm()) {
      step.messages.assign(e.messages().begin() + t * n, e.messages().begin() + (t + 1) * n);
    }
    return step;
  }
  void Stepped(const envs::Env& env, int episode, const actor::ProbeStep&,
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
  std::shared_ptr<const core::EnvSpec> spec_;
  envs::Demonstrations demos_;
  int episodes_;
  std::vector<float> obs_;
};

}  // namespace

std::unique_ptr<WatchSession::Source> MakePolicySource(nlohmann::json info,
                                                       actor::PolicyCheckpoint checkpoint,
                                                       std::unique_ptr<actor::PolicyProbe> probe,
                                                       int episodes, uint64_t seed) {
  return std::make_unique<PolicySource>(std::move(info), std::move(checkpoint), std::move(probe),
                                        episodes, seed);
}

std::unique_ptr<WatchSession::Source> MakeRunSource(nlohmann::json info,
                                                    actor::PolicyCheckpoint checkpoint,
                                                    std::unique_ptr<actor::PolicyProbe> probe,
                                                    int episodes, uint64_t seed, PolicyFeed feed,
                                                    int64_t version) {
  auto source = std::make_unique<PolicySource>(std::move(info), std::move(checkpoint),
                                               std::move(probe), episodes, seed);
  source->Follow(std::move(feed), version);
  return source;
}

std::unique_ptr<WatchSession::Source> MakeDemoSource(std::string file,
                                                     std::shared_ptr<const core::EnvSpec> spec,
                                                     envs::Demonstrations demos, int episodes) {
  return std::make_unique<DemoSource>(std::move(file), std::move(spec), std::move(demos),
                                      episodes);
}

}  // namespace mixture::ui
