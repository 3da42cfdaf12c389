// The comm wrapper's team observation of a recorded step (§2.7): what envs::VectorEnv shows a
// policy with comm_size kCommSize, rebuilt from a demonstration episode's observations and
// messages (the learner's BC and discriminator batches of comm demonstrations).
#pragma once

#include "core/env_spec.h"
#include "demo.pb.h"

namespace mixture::envs {

// Writes the comm-wrapped team observation of step `t` of `episode` as envs::VectorEnv lays it
// out with comm_size kCommSize (spec.team_obs_size(kCommSize) floats): per agent in env order,
// one one-hot slot per sender in CommSlotSenders order holding the sender's message at t-1
// (0 at t = 0), then the agent's base observation. Preconditions: 0 <= t < length, the episode
// carries messages in [0, kCommSize) and the spec's observation layout.
void BuildCommObservation(const core::EnvSpec& spec, const proto::DemoEpisode& episode, int t,
                          float* out);

}  // namespace mixture::envs
