#include "envs/demos/demo_gen.h"

#include <string>

#include "common/rng.h"
#include "envs/env.h"
#include "envs/heuristics/heuristic.h"

namespace mixture::envs {
namespace {

Status CheckActions(const core::EnvSpec& spec, const int32_t* actions, int64_t episode, int t) {
  for (int i = 0; i < spec.num_agents(); ++i) {
    if (actions[i] >= 0 && actions[i] < spec.num_actions(i)) continue;
    return InternalError(spec.preset + " heuristic: episode " + std::to_string(episode) + " step " +
                         std::to_string(t) + " agent " + spec.agent_ids[i] + ": action " +
                         std::to_string(actions[i]) + " outside [0, " +
                         std::to_string(spec.num_actions(i)) + ")");
  }
  return Status::Ok();
}

// Plays episode `index` to its end (win or cap).
StatusOr<proto::DemoEpisode> PlayEpisode(Env& env, Heuristic& expert, uint64_t seed,
                                         int64_t index) {
  const core::EnvSpec& spec = env.spec();
  const int n = spec.num_agents();
  env.Reset(seed);
  expert.Reset(Rng::DeriveSeed(seed, 2));  // an independent stream, as in envs stats
  proto::DemoEpisode episode;
  std::vector<float> rewards(n);
  StepResult result;
  while (!result.done) {
    const int t = env.t();
    const int64_t obs_at = episode.obs_size();
    const int64_t act_at = episode.actions_size();
    episode.mutable_obs()->Resize(obs_at + spec.total_obs_size, 0.0f);
    episode.mutable_actions()->Resize(act_at + n, 0);
    float* obs = episode.mutable_obs()->mutable_data() + obs_at;
    int32_t* actions = episode.mutable_actions()->mutable_data() + act_at;
    env.Observe(obs);
    expert.Act(obs, actions);
    RETURN_IF_ERROR(CheckActions(spec, actions, index, t));
    result = env.Step(actions, rewards.data());
    episode.set_length(episode.length() + 1);
  }
  episode.set_won(result.won);
  return episode;
}

}  // namespace

StatusOr<std::vector<proto::DemoEpisode>> GenerateDemos(std::shared_ptr<const core::EnvSpec> spec,
                                                        int64_t min_steps, uint64_t seed,
                                                        const DemoProgressFn& progress) {
  if (min_steps < 1) {
    return InvalidArgumentError("min_steps must be >= 1, got " + std::to_string(min_steps));
  }
  std::unique_ptr<Env> env = MakeEnv(spec);
  std::unique_ptr<Heuristic> expert = MakeHeuristic(spec);
  std::vector<proto::DemoEpisode> episodes;
  int64_t steps = 0;
  int64_t reported = 0;
  while (steps < min_steps) {
    const int64_t k = static_cast<int64_t>(episodes.size());
    ASSIGN_OR_RETURN(proto::DemoEpisode episode,
                     PlayEpisode(*env, *expert, Rng::DeriveSeed(seed, k), k));
    steps += episode.length();
    episodes.push_back(std::move(episode));
    if (progress && steps - reported >= kDemoProgressInterval) {
      progress(steps, static_cast<int64_t>(episodes.size()));
      reported = steps;
    }
  }
  if (progress && reported != steps) progress(steps, static_cast<int64_t>(episodes.size()));
  return episodes;
}

}  // namespace mixture::envs
