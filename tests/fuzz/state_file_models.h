// The learner models and optimisers the state-file fuzz target loads archives into, and the seed
// files fuzz_seeds writes for it (tests/fuzz/state_file_fuzz.cc): pp_easy's MIXTURE models
// (fully connected communication, MLP reverse model, mixed discriminator) at width 8, so that a
// seed is a few kilobytes, with the learner's optimiser split (learner/learner.cc: the policy's
// core, communication and reverse parameters; the critic's; the discriminator's). A
// `mixture train --inprocess` run with `hidden: 8` writes policy, critic and their optimiser
// files of these shapes. Includes LibTorch: fuzz build only. Not thread-safe.
#pragma once

#include <torch/torch.h>

#include <memory>
#include <string>

#include "common/status.h"
#include "core/env_spec.h"
#include "learner/adam_step.h"
#include "model/critic.h"
#include "model/discriminator.h"
#include "model/team_policy.h"

namespace mixture::fuzz {

// The files of a learner checkpoint (RUN/state/), in Learner::Save's order.
inline constexpr const char* kStateFileNames[] = {"policy.pt",        "critic.pt",
                                                  "discriminator.pt", "policy_opt.pt",
                                                  "critic_opt.pt",    "discriminator_opt.pt",
                                                  "state.pt"};
inline constexpr int kNumStateFiles = 7;

struct StateFileModels {
  StateFileModels(std::shared_ptr<const core::EnvSpec> spec, const core::ModelConfig& model);

  std::shared_ptr<const core::EnvSpec> spec;
  model::TeamPolicy policy;
  model::Critic critic;
  model::Discriminator discriminator;
  learner::Adam policy_opt, critic_opt, discriminator_opt;
};

// The models of the header comment (CHECKs that pp_easy's reference config builds).
std::unique_ptr<StateFileModels> MakeStateFileModels();

// Writes state file `file` (an index of kStateFileNames) of `m` as the learner writes it (the
// archive the fuzz target's reads compare with, state_files.h ParseArchive).
void WriteStateFile(const StateFileModels& m, int file, torch::serialize::OutputArchive& ar);

// Writes one file per name of kStateFileNames into `dir` with the learner's writers
// (learner::WriteArchive, Module::save, Adam::Save after one step so that the optimiser files
// hold moments; state.pt with the keys and dtypes learner_state.cc's WriteState writes).
Status WriteStateFileSeeds(StateFileModels& m, const std::string& dir);

}  // namespace mixture::fuzz
