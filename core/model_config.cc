#include "core/model_config.h"

#include <cstdio>

namespace mixture::core {
namespace {

// `heads` attention heads over `hidden` features: each head gets hidden / heads of them.
Status CheckHeads(const char* field, int heads, int hidden) {
  if (heads < 1 || heads > hidden || hidden % heads != 0) {
    return InvalidArgumentError(std::string(field) + " " + std::to_string(heads) + " must divide hidden " +
                                std::to_string(hidden) + " (each head attends over hidden / " + field +
                                " features)");
  }
  return Status::Ok();
}

std::string Quoted(const char* name) { return std::string("'") + name + "'"; }

std::string Number(double v) {
  char text[32];
  std::snprintf(text, sizeof(text), "%g", v);
  return text;
}

}  // namespace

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
  if (c.comm == CommKind::kAttention) RETURN_IF_ERROR(CheckHeads("comm_heads", c.comm_heads, c.hidden));
  if (c.mim == MimKind::kAttention) RETURN_IF_ERROR(CheckHeads("reverse_heads", c.reverse_heads, c.hidden));
  if (!(c.lambda_mim >= 0 && c.lambda_mim <= 1000))  // NaN fails too
    return InvalidArgumentError("lambda_mim must be a finite number in [0, 1000], got " + std::to_string(c.lambda_mim));
  if (c.comm_size < 0) return InvalidArgumentError("comm_size must be >= 0");
  if (c.discriminator_width <= 0 || c.discriminator_width > 4096)
    return InvalidArgumentError("discriminator_width must be in [1, 4096], got " + std::to_string(c.discriminator_width));
  return Status::Ok();
}

Status ValidateArchitecture(const ModelConfig& c) {
  const std::string comm = Quoted(CommKindName(c.comm)), reverse = Quoted(MimKindName(c.mim));
  if (c.mim != MimKind::kNone && c.comm == CommKind::kNone) {
    return InvalidArgumentError("reverse_model " + reverse + " needs comm 'fully_connected' or 'attention' "
                                "(the reference's MIM agents communicate), got comm 'none'");
  }
  if (c.mim == MimKind::kAttention && c.comm != CommKind::kAttention) {
    return InvalidArgumentError("reverse_model 'attention' needs comm 'attention' (FullAttentionMIMAgents), got comm " +
                                comm + " (use reverse_model 'mlp')");
  }
  if (c.mim != MimKind::kNone && c.lambda_mim == 0) {
    return InvalidArgumentError("reverse_model " + reverse + " needs lambda_mim > 0 (0 leaves it unused)");
  }
  if (c.mim == MimKind::kNone && c.lambda_mim != 0) {
    return InvalidArgumentError("lambda_mim " + Number(c.lambda_mim) +
                                " needs a reverse_model ('mlp' or 'attention'), got reverse_model 'none'");
  }
  return Status::Ok();
}

StatusOr<CommKind> ParseCommKind(const std::string& name, const char* field) {
  for (CommKind k : {CommKind::kNone, CommKind::kFullyConnected, CommKind::kAttention}) {
    if (name == CommKindName(k)) return k;
  }
  return InvalidArgumentError(std::string(field) + ": unknown value '" + name + "' (none|fully_connected|attention)");
}

StatusOr<MimKind> ParseMimKind(const std::string& name, const char* field) {
  for (MimKind k : {MimKind::kNone, MimKind::kMlp, MimKind::kAttention}) {
    if (name == MimKindName(k)) return k;
  }
  return InvalidArgumentError(std::string(field) + ": unknown value '" + name + "' (none|mlp|attention)");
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
