// ModelConfig: the plain description of an agent group's learned models (policy communication,
// MIM reverse model, critic width, discriminator), shared by the learner and the actors. No torch.
// ReferenceModelConfig gives the settings of each method of the paper (§8.1, §8.2).
#pragma once

#include <string>

#include "common/status.h"

namespace mixture::core {

// Same-step differentiable communication between the agents' policies.
enum class CommKind {
  kNone,            // RecurrentAgents (§5.3): head_c(z_i)
  kFullyConnected,  // RecurrentCommChannelAgents (§5.4): head_c(concat of all embeddings)
  kAttention,       // RecurrentAttentionCommAgents (§5.5): head_c(LN(Z + ReLU(MHA(Z))))
};

// Mutual-information-maximisation reverse model (§5.6).
enum class MimKind {
  kNone,
  kMlp,        // RecurrentMIMAgents2: per-class MLP over the others' [logits, z] and own logits
  kAttention,  // FullAttentionMIMAgents: per-class reverse attention over [logits_j, z_j] tokens
};

// GAIL discriminator input (§6.1).
enum class DiscriminatorKind {
  kNone,   // environment reward (MARL) or no online reward (BC+DC)
  kLocal,  // FullyLocalGAILReward: own observation + own action
  kMixed,  // MixedGAILReward: all observations (within-class permuted) + own action
};

// Methods of the paper (§8.1).
enum class Method { kMarl, kBcDc, kNcMaGail, kMaGail, kMixture };

struct ModelConfig {
  CommKind comm = CommKind::kNone;
  MimKind mim = MimKind::kNone;
  int hidden = 64;          // H (fc_dim): encoder / GRU / critic width
  // Heads of the attention communication (comm = kAttention); each attends over H / heads
  // features, so heads must divide H. The reference uses 2.
  int comm_heads = 2;
  // The attention communication's output: true (reference) LayerNorm(Z + ReLU(MHA(Z)));
  // false Z + ReLU(MHA(Z)) (no LayerNorm parameters).
  bool comm_layer_norm = true;
  // Heads of each class's reverse attention RA_c (mim = kAttention); must divide H. Reference 2.
  int reverse_heads = 2;
  double lambda_mim = 0.0;  // weight of the MIM loss (0.1 easy, 0.01 medium/hard)
  // Within-class random permutation of concatenated per-agent inputs (§1.2).
  bool permute_within_classes = true;
  // QUIRK Q4: the attention reverse model sees its own target token (reference behaviour).
  bool mim_include_self = true;
  // QUIRK Q5: the MIM target z_i is the live GRU output (not detached), so the MIM loss also
  // trains the encoder / GRU through the target (reference behaviour, false). true detaches it:
  // the reverse model then chases z_i and gradients reach the encoder / GRU only through the
  // reverse model's inputs.
  bool mim_detach_target = false;
  // 0, or the number of discrete messages of the comm wrapper (26): observation sizes are then
  // EnvSpec::comm_obs_size and logits are [comm_size message logits | env action logits].
  int comm_size = 0;
  DiscriminatorKind discriminator = DiscriminatorKind::kNone;
  int discriminator_width = 64;
  // Rollout / evaluation steps sample through the hand-written forward pass
  // (learner/fused_ppo.h, FusedSampler) instead of LibTorch operators. Follows
  // TrainerConfig::fused_update.
  bool fused_sampling = true;
};

// The configuration the reference code uses for `method` at the easy (5x5) level or at
// medium/hard (10x10, 20x20).
ModelConfig ReferenceModelConfig(Method method, bool easy);

// Checks what building the models needs (ranges, heads dividing hidden); errors name the
// field. TeamPolicy CHECKs it.
Status ValidateModelConfig(const ModelConfig& config);

// Checks that the policy is one the reference's agent classes define (§5.3-§5.6) and that the
// MIM weight and the reverse model go together: a reverse model needs differentiable
// communication (attention reverse model: attention communication) and lambda_mim > 0;
// lambda_mim > 0 needs a reverse model. Errors name the fields (those of TrainConfig).
Status ValidateArchitecture(const ModelConfig& config);

// Parses a TrainConfig `comm` / `reverse_model` value (the names below); errors name `field`.
StatusOr<CommKind> ParseCommKind(const std::string& name, const char* field);
StatusOr<MimKind> ParseMimKind(const std::string& name, const char* field);

const char* CommKindName(CommKind kind);
const char* MimKindName(MimKind kind);

}  // namespace mixture::core
