// `mixture envs stats|list`: reference-policy episode statistics and the preset table.
#include <cstdio>
#include <memory>
#include <string>

#include "common/json.h"
#include "core/env_spec.h"
#include "envs/heuristics/policy_stats.h"
#include "tools/commands.h"

namespace mixture::tools {
namespace {

struct StatsFlags {
  EnvFlags env;
  std::string policy = "random";
  int episodes = 300;
  uint64_t seed = 0;
  bool json = false;
};

void Progress(int done, int total) { std::fprintf(stderr, "\r%d/%d episodes", done, total); }

Status RunStats(const StatsFlags& f) {
  ASSIGN_OR_RETURN(auto spec, core::MakeEnvSpec(f.env.preset, {f.env.n_fires, f.env.max_steps}));
  ASSIGN_OR_RETURN(auto policy, envs::ParseReferencePolicy(f.policy));
  if (f.episodes <= 0) return InvalidArgumentError("--episodes must be > 0");
  const bool fire = spec->domain == core::Domain::kFireCommander ||
                    spec->domain == core::Domain::kSimpleFireCommander;
  auto stats = envs::RunReferencePolicy(spec, policy, f.episodes, f.seed,
                                        f.json ? nullptr : Progress);
  if (!f.json) std::fprintf(stderr, "\n");
  const envs::LengthStats s = envs::Summarize(stats.lengths);
  JsonObject out;
  out.Add("env", f.env.preset).Add("policy", f.policy).Add("episodes", f.episodes);
  out.Add("mean", s.mean).Add("std", s.std).Add("median", s.median).Add("max", s.max);
  out.Add("won_fraction", stats.won_fraction);
  if (fire && policy == envs::ReferencePolicy::kStay) {
    JsonObject burning;
    for (size_t k = 0; k < envs::kBurningCheckpoints.size(); ++k) {
      burning.Add("t" + std::to_string(envs::kBurningCheckpoints[k]), stats.burning_cells[k]);
    }
    out.Add("burning_cells", burning);
  }
  if (f.json) {
    std::printf("%s\n", out.ToString().c_str());
  } else {
    std::printf("%s %s over %d episodes: mean %.3f std %.3f median %.1f max %.0f won %.3f\n",
                f.env.preset.c_str(), f.policy.c_str(), f.episodes, s.mean, s.std, s.median,
                s.max, stats.won_fraction);
    for (size_t k = 0; fire && k < stats.burning_cells.size() &&
                       policy == envs::ReferencePolicy::kStay; ++k) {
      std::printf("  burning cells after t=%d: %.3f\n", envs::kBurningCheckpoints[k],
                  stats.burning_cells[k]);
    }
  }
  return Status::Ok();
}

Status RunList() {
  std::printf("%-11s %4s %6s %4s  classes (name x count: obs, actions)\n", "preset", "map",
              "vision", "cap");
  for (const auto& name : core::PresetNames()) {
    auto spec = *core::MakeEnvSpec(name);
    std::printf("%-11s %4d %6d %4d ", name.c_str(), spec->map_size, spec->vision,
                spec->max_steps);
    for (const auto& c : spec->classes) {
      std::printf(" %s x %d: %d, %d;", c.name.c_str(), c.count, c.obs_size, c.num_actions);
    }
    std::printf("\n");
  }
  return Status::Ok();
}

}  // namespace

void RegisterEnvsCommand(CLI::App& app, Status* result) {
  auto* envs_cmd = app.add_subcommand("envs", "environment presets and reference statistics");
  envs_cmd->require_subcommand(1);
  auto flags = std::make_shared<StatsFlags>();
  auto* stats = envs_cmd->add_subcommand(
      "stats", "episode-length statistics of a random, stay or heuristic policy");
  AddEnvFlags(stats, &flags->env);
  stats->add_option("--policy", flags->policy, "random|stay|heuristic")->capture_default_str();
  stats->add_option("--episodes", flags->episodes, "episodes to run")->capture_default_str();
  stats->add_option("--seed", flags->seed, "base seed")->capture_default_str();
  stats->add_flag("--json", flags->json, "print one JSON object");
  stats->callback([flags, result] { *result = RunStats(*flags); });
  auto* list = envs_cmd->add_subcommand("list", "list presets with their agent classes");
  list->callback([result] { *result = RunList(); });
}

}  // namespace mixture::tools
