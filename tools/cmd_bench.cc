// `mixture bench envs`: single-thread environment throughput (random actions, observation
// encoding included) and the expert heuristic's rate.
#include <chrono>
#include <cstdio>
#include <memory>
#include <vector>

#include "common/json.h"
#include "common/rng.h"
#include "envs/env.h"
#include "envs/heuristics/heuristic.h"
#include "envs/vector_env.h"
#include "tools/commands.h"

namespace mixture::tools {
namespace {

using Clock = std::chrono::steady_clock;

struct BenchFlags {
  EnvFlags env;
  double seconds = 2.0;
  int num_envs = 64;
  bool json = false;
};

double Elapsed(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

// Random actions through a VectorEnv: returns team steps per second.
double RandomRate(std::shared_ptr<const core::EnvSpec> spec, int num_envs, double seconds) {
  envs::VectorEnv venv(spec, num_envs, 1);
  const int n = spec->num_agents();
  std::vector<int32_t> actions(static_cast<size_t>(num_envs) * n);
  Rng rng(2);
  int64_t steps = 0;
  float sink = 0;
  const auto start = Clock::now();
  while (true) {
    for (int round = 0; round < 64; ++round) {
      for (int e = 0; e < num_envs; ++e) {
        for (int i = 0; i < n; ++i) {
          actions[e * n + i] = static_cast<int32_t>(rng.UniformInt(spec->num_actions(i)));
        }
      }
      venv.Step(actions.data());
      sink += venv.observations()[0];
    }
    steps += 64LL * num_envs;
    if (Elapsed(start) >= seconds) break;
  }
  const double rate = static_cast<double>(steps) / Elapsed(start);
  return sink == -12345.0f ? 0.0 : rate;  // keeps the observations live
}

// The heuristic acting in one env (observation, heuristic, step).
double HeuristicRate(std::shared_ptr<const core::EnvSpec> spec, double seconds) {
  auto env = envs::MakeEnv(spec);
  auto heuristic = envs::MakeHeuristic(spec);
  const int n = spec->num_agents();
  std::vector<float> obs(spec->total_obs_size), rewards(n);
  std::vector<int32_t> actions(n);
  int64_t steps = 0;
  uint64_t episode = 0;
  const auto start = Clock::now();
  while (Elapsed(start) < seconds) {
    env->Reset(episode);
    heuristic->Reset(Rng::DeriveSeed(episode++, 2));
    envs::StepResult r;
    while (!r.done) {
      env->Observe(obs.data());
      heuristic->Act(obs.data(), actions.data());
      r = env->Step(actions.data(), rewards.data());
      ++steps;
    }
  }
  return static_cast<double>(steps) / Elapsed(start);
}

Status RunBench(const BenchFlags& f) {
  ASSIGN_OR_RETURN(auto spec, core::MakeEnvSpec(f.env.preset, {f.env.n_fires, f.env.max_steps}));
  if (f.seconds <= 0) return InvalidArgumentError("--seconds must be > 0");
  if (f.num_envs <= 0) return InvalidArgumentError("--num-envs must be > 0");
  const double random_rate = RandomRate(spec, f.num_envs, f.seconds);
  const double heuristic_rate = HeuristicRate(spec, f.seconds);
  JsonObject out;
  out.Add("env", f.env.preset).Add("num_envs", f.num_envs).Add("seconds", f.seconds);
  out.Add("team_steps_per_sec", random_rate);
  out.Add("heuristic_team_steps_per_sec", heuristic_rate);
  if (f.json) {
    std::printf("%s\n", out.ToString().c_str());
  } else {
    std::printf("%s: %.3g team-steps/s (random actions, %d envs, 1 thread); heuristic %.3g "
                "team-steps/s\n", f.env.preset.c_str(), random_rate, f.num_envs, heuristic_rate);
  }
  return Status::Ok();
}

}  // namespace

void RegisterBenchCommand(CLI::App& app, Status* result) {
  auto* bench = app.add_subcommand("bench", "micro-benchmarks");
  bench->require_subcommand(1);
  auto flags = std::make_shared<BenchFlags>();
  auto* envs_cmd = bench->add_subcommand("envs", "environment and heuristic team-steps/s");
  AddEnvFlags(envs_cmd, &flags->env);
  envs_cmd->add_option("--seconds", flags->seconds, "time per measurement")->capture_default_str();
  envs_cmd->add_option("--num-envs", flags->num_envs, "env copies in the VectorEnv")
      ->capture_default_str();
  envs_cmd->add_flag("--json", flags->json, "print one JSON object");
  envs_cmd->callback([flags, result] { *result = RunBench(*flags); });
  RegisterLearnerBench(bench, result);
  RegisterDdsBench(bench, result);
}

}  // namespace mixture::tools
