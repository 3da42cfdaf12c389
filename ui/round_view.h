// RoundView: what the demonstrator (or a viewer) sees of one episode — the cells the seeing
// robots' vision covers, the prey and fires found so far — and the round's counters and score
// (docs/human-demos.md, "Score"). Reads the env through its public accessors only.
// Not thread-safe (its owner's lock guards it).
#pragma once

#include <cstdint>
#include <set>
#include <utility>

#include <nlohmann/json.hpp>

#include "envs/env.h"

namespace mixture::ui {

class RoundView {
 public:
  explicit RoundView(const core::EnvSpec& spec) : spec_(spec) {}

  // At the start of an episode (after env.Reset).
  void Reset(const envs::Env& env);
  // Just before env.Step(actions): counts the fires the action robots put out.
  void BeforeStep(const envs::Env& env, const int32_t* actions);
  // Just after env.Step: what the robots now see.
  void AfterStep(const envs::Env& env) { Look(env); }

  // {"prey": [...], "fires": [...], "seen": [...], "stats": {...}}; `reveal` shows every prey
  // and fire, not only the found ones.
  nlohmann::json Json(const envs::Env& env, bool reveal) const;
  // The round's score: FC/SFC 10 per fire put out + 1 per fire found - 5 per cell still burning
  // at the end; PP/PCP the steps left under the cap when won, else 0.
  int Score(const envs::Env& env, bool won) const;

  int fires_found() const { return static_cast<int>(found_fires_.size()); }
  int fires_extinguished() const { return extinguished_; }

 private:
  using CellKey = std::pair<int, int>;
  void Look(const envs::Env& env);
  bool Seen(int x, int y) const { return seen_.count({x, y}) > 0; }

  const core::EnvSpec& spec_;
  std::set<CellKey> seen_;          // covered by a seeing robot's vision this step
  std::set<CellKey> found_fires_;   // every burning cell a seeing robot has covered
  std::set<CellKey> known_burning_; // found and not put out since
  bool prey_found_ = false;
  int extinguished_ = 0;
};

// Domain short name: "pp", "pcp", "fc" or "sfc".
const char* DomainName(core::Domain domain);

// The page's names of the env actions by index ("up" ... "stay", then "capture" / "extinguish").
nlohmann::json ActionNames(const core::EnvSpec& spec);
// The comm wrapper's 26 symbols as the page labels them, "A" to "Z".
nlohmann::json CommSymbols();

// The page's "robots" array: env order, class, position, the step's choices (-1 = none) and, for
// PCP capture robots, whether they have captured. `messages` / `last_messages` null without comm.
nlohmann::json RobotsJson(const envs::Env& env, const int32_t* actions, const int32_t* messages,
                          const int32_t* last_messages);

// The fields every page state starts with: mode, version, the env (preset, domain, map, vision,
// cap), the comm settings and the action names.
nlohmann::json PageStateHeader(const char* mode, int64_t version, const core::EnvSpec& spec,
                               bool with_comm);

// One row of the page's "rounds" table.
nlohmann::json RoundRowJson(int64_t round, bool won, int steps, int score, int max_steps);

}  // namespace mixture::ui
