// Episode helpers shared by the env tests: random-action demo episodes and the actions of one
// heuristic-played episode.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "common/rng.h"
#include "demo.pb.h"
#include "envs/env.h"
#include "envs/heuristics/heuristic.h"

namespace mixture::envs::testing_util {

// Episodes of uniformly random actions (optionally random messages) recorded from one env.
inline std::vector<proto::DemoEpisode> RandomEpisodes(std::shared_ptr<const core::EnvSpec> spec,
                                                      int count, uint64_t seed,
                                                      bool with_messages = false) {
  std::unique_ptr<Env> env = MakeEnv(spec);
  Rng rng(seed);
  std::vector<proto::DemoEpisode> out;
  const int n = spec->num_agents();
  std::vector<float> obs(spec->total_obs_size), rewards(n);
  std::vector<int32_t> actions(n);
  for (int k = 0; k < count; ++k) {
    env->Reset(Rng::DeriveSeed(seed, k));
    proto::DemoEpisode e;
    StepResult r;
    while (!r.done) {
      env->Observe(obs.data());
      for (float v : obs) e.add_obs(v);
      for (int i = 0; i < n; ++i) {
        actions[i] = static_cast<int32_t>(rng.UniformInt(spec->num_actions(i)));
        e.add_actions(actions[i]);
        if (with_messages) e.add_messages(static_cast<int32_t>(rng.UniformInt(core::kCommSize)));
      }
      r = env->Step(actions.data(), rewards.data());
      e.set_length(e.length() + 1);
    }
    e.set_won(r.won);
    out.push_back(std::move(e));
  }
  return out;
}

// Every team action `expert` takes in one episode of `spec` seeded with env_seed.
inline std::vector<int32_t> HeuristicActions(std::shared_ptr<const core::EnvSpec> spec,
                                             Heuristic& expert, uint64_t env_seed,
                                             uint64_t heuristic_seed) {
  auto env = MakeEnv(spec);
  env->Reset(env_seed);
  expert.Reset(heuristic_seed);
  std::vector<float> obs(spec->total_obs_size), rewards(spec->num_agents());
  std::vector<int32_t> actions(spec->num_agents()), all;
  StepResult r;
  while (!r.done) {
    env->Observe(obs.data());
    expert.Act(obs.data(), actions.data());
    all.insert(all.end(), actions.begin(), actions.end());
    r = env->Step(actions.data(), rewards.data());
  }
  return all;
}

}  // namespace mixture::envs::testing_util
