// TrainerConfig: every setting of one training run as a plain struct (no torch), with the
// reference defaults of spec §7-§8 for a (preset, method) pair. The quirks of spec §13.1 that
// change learning are named fields; docs/algorithm.md gives the defaults and the reasons.
#pragma once

#include <cstdint>
#include <string>

#include "common/status.h"
#include "core/env_spec.h"
#include "core/model_config.h"

namespace mixture::proto {
class TrainConfig;
}

namespace mixture::core {

enum class Difficulty { kEasy, kMedium, kHard };

struct TrainerConfig {
  std::string preset;                  // env preset
  Method method = Method::kMixture;
  ModelConfig model;

  // Rollouts (§7.1). The reference uses one env; many envs is the default here for speed.
  int num_envs = 16;                   // E env copies stepped together
  int rollout_steps = 4096;            // team steps per iteration (each env: whole episodes)
  int segment_length = 8;              // truncated BPTT
  // Optimisation.
  int iterations = 500;                // PPO iterations (BC epochs for BC+DC)
  int epochs = 3;
  int minibatch_segments = 8;          // PPO minibatch, in segments (8 easy, 32 medium/hard)
  double lr = 1e-3;                    // policy lr (and the single Adam's lr when combined)
  double critic_lr = 1e-3;
  double gamma = 0.99;
  double gae_lambda = 0.5;
  double clip = 0.2;
  double value_coef = 1.0;
  // Q10: global grad-norm clip, 5.0 under the PPO trainer (easy), 0 = none (combined trainer).
  double grad_clip = 5.0;
  // Combined BC + PPO (§7.3): medium/hard. bc_weight 0 = no BC term.
  bool combined = false;
  double bc_weight = 0.0;
  int bc_minibatch = 32;               // trajectories per BC minibatch
  // Discriminator (§6.2). Q1: the reference's effective lr is Adam's default 1e-3.
  double discriminator_lr = 1e-3;
  int discriminator_minibatch = 128;
  // Q2: reproduce the reference's untrained attention / reverse model under the PPO trainer
  // (easy level) and the BC trainer (BC+DC). false = optimise every module (fixed).
  bool q2_untrained_comm_modules = false;
  // Q3: reproduce the BC hidden-state carry from the wrong (PPO) minibatch. false = fixed.
  bool q3_bc_hidden_from_ppo = false;
  // Q6: the reward normaliser's std with a single value is the running mean (reference, true:
  // the run's first reward becomes ~+1); false uses 1 until a second value arrives (fixed).
  // Q5 (MIM target not detached) is model.mim_detach_target.
  bool q6_first_std_is_mean = true;
  // BC+DC (offline): `iterations` counts BC epochs (250); minibatch in trajectories.
  int bc_offline_minibatch = 8;
  // PPO updates (with the combined trainer's BC term), rollout / evaluation sampling, critic
  // values and the discriminator run hand-written forward / backward passes
  // (learner/fused_ppo.h): the same losses and gradients as LibTorch autograd up to float
  // rounding, without its per-op overhead. false = LibTorch operators everywhere. BC+DC's
  // offline BC epochs always use LibTorch.
  bool fused_update = true;
  // Threads one fused PPO / BC minibatch is split over (its segments, balanced by steps; the
  // per-thread gradients are summed). Changes results only by float rounding. With more than
  // one, OpenBLAS defaults to one thread (learner::DefaultBlasThreads).
  int update_threads = 2;
  // Evaluation (§8.2, §8.4).
  int eval_every = 10;                 // iterations (epochs for BC+DC)
  int eval_episodes = 100;
  int final_repeats = 10;
  uint64_t seed = 0;
  std::string demo_file;               // empty = generate heuristic demos at start
  int64_t demo_steps = 10000;          // when generating
  // The generated demonstrations' env (0 = the preset's): the reference's training files,
  // 2 fires at fc_medium, 3 fires and an 800-step cap at fc_hard.
  int demo_n_fires = 0;
  int demo_max_steps = 0;
};

Difficulty DifficultyOf(const std::string& preset);
StatusOr<Method> ParseMethod(const std::string& name);
const char* MethodName(Method method);

// The reference settings for `method` on `preset` (§8.1-§8.3): trainer, width, minibatches,
// learning rates and BC weights of the per-environment table, iteration counts.
StatusOr<TrainerConfig> ReferenceTrainerConfig(const std::string& preset, Method method);

// The env options of the demonstrations `train` generates (demo_n_fires, demo_max_steps).
EnvOptions DemoEnvOptions(const TrainerConfig& config);

// Checks ranges; errors name the field.
Status ValidateTrainerConfig(const TrainerConfig& config);

// Whether the config's method trains on demonstrations.
bool NeedsDemos(const TrainerConfig& config);

// The reference config of the file's (or the given) preset and method, with every field the
// file sets applied on top. `preset` / `method` non-empty override the file's.
StatusOr<TrainerConfig> ResolveTrainerConfig(const proto::TrainConfig& file,
                                             const std::string& preset, const std::string& method);
// The config recorded in a checkpoint manifest (`manifest_path` names it in errors), resolved and
// validated: a manifest is outside input like any config file.
StatusOr<TrainerConfig> CheckpointTrainerConfig(const proto::TrainConfig& recorded,
                                                const std::string& manifest_path);
// Every field of `config` (a complete record for manifests).
void ToProto(const TrainerConfig& config, proto::TrainConfig* out);

}  // namespace mixture::core
