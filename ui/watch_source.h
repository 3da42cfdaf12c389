// Where a WatchSession's episodes come from (private to ui/watch_session*.cc): a checkpoint's or
// a run's policy, or a demo file replayed by its actions. Not thread-safe: the session calls a
// source with its lock held.
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "actor/policy_probe.h"
#include "core/env_spec.h"
#include "envs/demos/demo_io.h"
#include "envs/env.h"
#include "ui/watch_session.h"

namespace mixture::ui {

// Where the episodes come from: it chooses each team step of episode `episode` in `env` (the
// env the page shows) and keeps its own state in step with it. Mismatches are one-line
// strings (empty = none). Called with the session's lock held.
class WatchSession::Source {
 public:
  virtual ~Source() = default;
  virtual std::shared_ptr<const core::EnvSpec> spec() const = 0;
  virtual nlohmann::json Info() const = 0;  // "source" and what names it
  virtual int episodes() const = 0;
  virtual bool with_comm() const = 0;
  virtual uint64_t EpisodeSeed(int episode) const = 0;
  virtual void BeginEpisode(const envs::Env& env, int episode, std::string* mismatch) = 0;
  // False when the source has no step left at env.t() (a demo episode's recorded end).
  virtual bool HasStep(int /*episode*/, int /*t*/) const { return true; }
  virtual actor::ProbeStep Decide(const envs::Env& env, int episode, std::string* mismatch) = 0;
  virtual void Stepped(const envs::Env& env, int episode, const actor::ProbeStep& step,
                       const envs::StepResult& result, std::string* mismatch) = 0;
};

// A checkpoint's policy (`info` names it) playing episode k from seed
// DeriveSeed(DeriveSeed(seed, 0), k).
std::unique_ptr<WatchSession::Source> MakePolicySource(nlohmann::json info,
                                                       actor::PolicyCheckpoint checkpoint,
                                                       std::unique_ptr<actor::PolicyProbe> probe,
                                                       int episodes, uint64_t seed);
// The same following a run: starts at policy version `version`, then takes the feed's newest
// weights at every episode start.
std::unique_ptr<WatchSession::Source> MakeRunSource(nlohmann::json info,
                                                    actor::PolicyCheckpoint checkpoint,
                                                    std::unique_ptr<actor::PolicyProbe> probe,
                                                    int episodes, uint64_t seed, PolicyFeed feed,
                                                    int64_t version);
// The first `episodes` episodes of demo file `file` (read into `demos`; its header fits `spec`).
std::unique_ptr<WatchSession::Source> MakeDemoSource(std::string file,
                                                     std::shared_ptr<const core::EnvSpec> spec,
                                                     envs::Demonstrations demos, int episodes);

}  // namespace mixture::ui
