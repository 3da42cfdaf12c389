#include "ui/round_view.h"

#include <algorithm>

#include "envs/fire_commander.h"
#include "envs/predator_prey.h"

namespace mixture::ui {
namespace {

const envs::FireEnvBase* AsFire(const envs::Env& env) {
  return dynamic_cast<const envs::FireEnvBase*>(&env);
}

// The prey cell of PP / PCP, or false for the fire domains.
bool PreyOf(const envs::Env& env, envs::Cell* prey) {
  if (const auto* pp = dynamic_cast<const envs::PredatorPrey*>(&env)) {
    *prey = pp->prey();
    return true;
  }
  if (const auto* pcp = dynamic_cast<const envs::PredatorCapture*>(&env)) {
    *prey = pcp->prey();
    return true;
  }
  return false;
}

nlohmann::json CellJson(int x, int y) { return nlohmann::json{{"x", x}, {"y", y}}; }

}  // namespace

const char* DomainName(core::Domain domain) {
  switch (domain) {
    case core::Domain::kPredatorPrey: return "pp";
    case core::Domain::kPredatorCapture: return "pcp";
    case core::Domain::kFireCommander: return "fc";
    case core::Domain::kSimpleFireCommander: return "sfc";
  }
  return "?";
}

nlohmann::json ActionNames(const core::EnvSpec& spec) {
  nlohmann::json names = {"up", "right", "down", "left", "stay"};
  if (spec.domain == core::Domain::kPredatorCapture) names.push_back("capture");
  if (spec.domain == core::Domain::kFireCommander ||
      spec.domain == core::Domain::kSimpleFireCommander) {
    names.push_back("extinguish");
  }
  return names;
}

nlohmann::json CommSymbols() {
  nlohmann::json symbols = nlohmann::json::array();
  for (int k = 0; k < core::kCommSize; ++k) symbols.push_back(std::string(1, char('A' + k)));
  return symbols;
}

nlohmann::json RobotsJson(const envs::Env& env, const int32_t* actions, const int32_t* messages,
                          const int32_t* last_messages) {
  const core::EnvSpec& spec = env.spec();
  nlohmann::json robots = nlohmann::json::array();
  const auto* capture = dynamic_cast<const envs::PredatorCapture*>(&env);
  int capture_index = 0;
  for (int i = 0; i < spec.num_agents(); ++i) {
    const core::AgentClass& c = spec.class_of(i);
    nlohmann::json r = {{"index", i},
                        {"id", spec.agent_ids[i]},
                        {"class", c.name},
                        {"blind", c.blind},
                        {"num_actions", c.num_actions},
                        {"x", env.agent_pos()[i].x},
                        {"y", env.agent_pos()[i].y},
                        {"action", actions[i]},
                        {"message", messages ? messages[i] : -1},
                        {"last_message", last_messages ? last_messages[i] : -1},
                        {"captured", false}};
    if (capture != nullptr && c.name == "capture") r["captured"] = capture->has_captured(capture_index++);
    robots.push_back(std::move(r));
  }
  return robots;
}

nlohmann::json PageStateHeader(const char* mode, int64_t version, const core::EnvSpec& spec,
                               bool with_comm) {
  return {{"mode", mode},
          {"version", version},
          {"preset", spec.preset},
          {"domain", DomainName(spec.domain)},
          {"map_size", spec.map_size},
          {"vision", spec.vision},
          {"max_steps", spec.max_steps},
          {"with_comm", with_comm},
          {"comm_size", core::kCommSize},
          {"comm_symbols", CommSymbols()},
          {"actions", ActionNames(spec)}};
}

nlohmann::json RoundRowJson(int64_t round, bool won, int steps, int score, int max_steps) {
  return {{"round", round}, {"won", won}, {"steps", steps}, {"score", score},
          {"steps_to_win", won ? steps : max_steps}};
}

void RoundView::Reset(const envs::Env& env) {
  seen_.clear();
  found_fires_.clear();
  known_burning_.clear();
  prey_found_ = false;
  extinguished_ = 0;
  Look(env);
}

void RoundView::Look(const envs::Env& env) {
  seen_.clear();
  const int m = spec_.map_size;
  const int v = spec_.vision;
  for (int i = 0; i < spec_.num_agents(); ++i) {
    if (spec_.class_of(i).blind) continue;
    const envs::Cell c = env.agent_pos()[i];
    for (int y = std::max(0, c.y - v); y <= std::min(m - 1, c.y + v); ++y) {
      for (int x = std::max(0, c.x - v); x <= std::min(m - 1, c.x + v); ++x) seen_.insert({x, y});
    }
  }
  if (const auto* fire = AsFire(env)) {
    for (const CellKey& c : seen_) {
      if (fire->burning(c.first, c.second)) {
        found_fires_.insert(c);
        known_burning_.insert(c);
      } else {
        known_burning_.erase(c);
      }
    }
  }
  envs::Cell prey;
  if (PreyOf(env, &prey) && Seen(prey.x, prey.y)) prey_found_ = true;
}

void RoundView::BeforeStep(const envs::Env& env, const int32_t* actions) {
  const auto* fire = AsFire(env);
  if (fire == nullptr) return;
  std::set<CellKey> put_out;
  for (int i = 0; i < spec_.num_agents(); ++i) {
    if (actions[i] != envs::kInteract) continue;
    const envs::Cell c = env.agent_pos()[i];
    if (fire->burning(c.x, c.y)) put_out.insert({c.x, c.y});
  }
  extinguished_ += static_cast<int>(put_out.size());
  for (const CellKey& c : put_out) known_burning_.erase(c);
}

nlohmann::json RoundView::Json(const envs::Env& env, bool reveal) const {
  nlohmann::json prey = nlohmann::json::array();
  nlohmann::json fires = nlohmann::json::array();
  nlohmann::json seen = nlohmann::json::array();
  for (const CellKey& c : seen_) seen.push_back({c.first, c.second});
  envs::Cell p;
  if (PreyOf(env, &p) && (reveal || prey_found_)) prey.push_back(CellJson(p.x, p.y));
  nlohmann::json stats = nlohmann::json::object();
  if (const auto* fire = AsFire(env)) {
    const int m = spec_.map_size;
    for (int y = 0; y < m; ++y) {
      for (int x = 0; x < m; ++x) {
        if (!fire->burning(x, y)) continue;
        if (reveal || known_burning_.count({x, y})) fires.push_back(CellJson(x, y));
      }
    }
    stats = {{"fires_found", fires_found()},
             {"fires_extinguished", extinguished_},
             {"fires_burning", static_cast<int>(fires.size())}};
  }
  return {{"prey", prey}, {"fires", fires}, {"seen", seen}, {"stats", stats}};
}

int RoundView::Score(const envs::Env& env, bool won) const {
  if (const auto* fire = AsFire(env)) {
    return 10 * extinguished_ + fires_found() - 5 * fire->num_burning();
  }
  return won ? spec_.max_steps - env.t() : 0;
}

}  // namespace mixture::ui
