#include "core/model_config.h"

namespace mixture::core {

ModelConfig ReferenceModelConfig(Method method, bool easy) {
  ModelConfig c;
  c.hidden = easy ? 64 : 256;
  switch (method) {
    case Method::kMarl:
      c.comm_size = 26;
      break;
    case Method::kBcDc:
      c.comm = CommKind::kAttention;
      break;
    case Method::kNcMaGail:
      c.discriminator = DiscriminatorKind::kLocal;
      break;
    case Method::kMaGail:
      c.comm_size = 26;
      c.discriminator = DiscriminatorKind::kLocal;
      break;
    case Method::kMixture:
      c.comm = easy ? CommKind::kFullyConnected : CommKind::kAttention;
      c.mim = easy ? MimKind::kMlp : MimKind::kAttention;
      c.lambda_mim = easy ? 0.1 : 0.01;
      c.discriminator = DiscriminatorKind::kMixed;
      break;
  }
  return c;
}

Status ValidateModelConfig(const ModelConfig& c) {
  if (c.hidden <= 0 || c.hidden > 4096)
    return InvalidArgumentError("hidden must be in [1, 4096], got " + std::to_string(c.hidden));
  const bool attention = c.comm == CommKind::kAttention || c.mim == MimKind::kAttention;
  if (attention && c.hidden % 2 != 0) {
    return InvalidArgumentError("hidden must be even for 2-head attention, got " +
                                std::to_string(c.hidden));
  }
  if (!(c.lambda_mim >= 0 && c.lambda_mim <= 1000))  // NaN fails too
    return InvalidArgumentError("lambda_mim must be a finite number in [0, 1000], got " + std::to_string(c.lambda_mim));
  if (c.comm_size < 0) return InvalidArgumentError("comm_size must be >= 0");
  if (c.discriminator_width <= 0 || c.discriminator_width > 4096)
    return InvalidArgumentError("discriminator_width must be in [1, 4096], got " + std::to_string(c.discriminator_width));
  return Status::Ok();
}

const char* CommKindName(CommKind kind) {
  switch (kind) {
    case CommKind::kNone:
      return "none";
    case CommKind::kFullyConnected:
      return "fully_connected";
    case CommKind::kAttention:
      return "attention";
  }
  return "?";
}

const char* MimKindName(MimKind kind) {
  switch (kind) {
    case MimKind::kNone:
      return "none";
    case MimKind::kMlp:
      return "mlp";
    case MimKind::kAttention:
      return "attention";
  }
  return "?";
}

}  // namespace mixture::core
