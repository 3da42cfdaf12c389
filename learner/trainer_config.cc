#include "learner/trainer_config.h"

#include <cmath>
#include <map>

#include "envs/env_spec.h"

namespace mixture::learner {
namespace {

struct Rates {
  double easy_lr, medium_lr, medium_bc, hard_lr, hard_bc;
};

// §8.2 learning rates and BC weights per (domain prefix, method).
Rates ReferenceRates(const std::string& domain, Method m) {
  const double p35 = std::pow(10.0, -3.5), p05 = std::pow(10.0, -0.5);
  static const std::map<std::pair<std::string, Method>, Rates> table = {
      {{"pp", Method::kMarl}, {p35, 1e-3, p05, p35, p05}},
      {{"pp", Method::kNcMaGail}, {1e-4, p35, 0.1, p35, 0.1}},
      {{"pp", Method::kMaGail}, {1e-3, 1e-3, p05, 1e-3, 0.1}},
      {{"pp", Method::kMixture}, {1e-3, 1e-3, p05, 1e-3, p05}},
      {{"pcp", Method::kMarl}, {p35, 1e-3, 0.1, 1e-3, 0.1}},
      {{"pcp", Method::kNcMaGail}, {1e-4, 1e-3, 0.1, 1e-3, 0.1}},
      {{"pcp", Method::kMaGail}, {1e-3, 1e-3, 0.1, 1e-3, 0.1}},
      {{"pcp", Method::kMixture}, {1e-3, p35, p05, p35, p05}},
      {{"fc", Method::kMarl}, {1e-4, 1e-3, 0.1, 1e-3, 0.1}},
      {{"fc", Method::kNcMaGail}, {1e-4, 1e-3, 0.1, 1e-3, 0.1}},
      {{"fc", Method::kMaGail}, {1e-3, 1e-3, 0.1, 1e-3, 0.1}},
      {{"fc", Method::kMixture}, {1e-3, 1e-3, p05, 1e-3, p05}},
  };
  auto it = table.find({domain, m});
  if (it != table.end()) return it->second;
  return {1e-3, 1e-3, 0.1, 1e-3, 0.1};  // BC+DC and the user-study presets
}

}  // namespace

Difficulty DifficultyOf(const std::string& preset) {
  if (preset.size() >= 4 && preset.compare(preset.size() - 4, 4, "easy") == 0) {
    return Difficulty::kEasy;
  }
  if (preset.size() >= 4 && preset.compare(preset.size() - 4, 4, "hard") == 0) {
    return Difficulty::kHard;
  }
  return Difficulty::kMedium;
}

StatusOr<Method> ParseMethod(const std::string& name) {
  if (name == "mixture") return Method::kMixture;
  if (name == "ma_gail") return Method::kMaGail;
  if (name == "nc_ma_gail") return Method::kNcMaGail;
  if (name == "bc_dc") return Method::kBcDc;
  if (name == "marl") return Method::kMarl;
  return InvalidArgumentError("--method: unknown method '" + name +
                              "' (mixture|ma_gail|nc_ma_gail|bc_dc|marl)");
}

const char* MethodName(Method method) {
  switch (method) {
    case Method::kMixture:
      return "mixture";
    case Method::kMaGail:
      return "ma_gail";
    case Method::kNcMaGail:
      return "nc_ma_gail";
    case Method::kBcDc:
      return "bc_dc";
    case Method::kMarl:
      return "marl";
  }
  return "?";
}

StatusOr<TrainerConfig> ReferenceTrainerConfig(const std::string& preset, Method method) {
  auto spec = envs::MakeEnvSpec(preset);
  if (!spec.ok()) return spec.status();
  TrainerConfig c;
  c.preset = preset;
  c.method = method;
  const Difficulty d = DifficultyOf(preset);
  const bool easy = d == Difficulty::kEasy;
  c.model = ReferenceModelConfig(method, easy);
  const std::string domain = preset.substr(0, preset.find('_'));
  const Rates r = ReferenceRates(domain, method);
  if (easy) {
    c.iterations = 500;
    c.minibatch_segments = 8;
    c.lr = c.critic_lr = r.easy_lr;
    c.grad_clip = 5.0;
    c.combined = false;
    c.bc_weight = 0.0;
  } else {
    c.iterations = 200;
    c.minibatch_segments = 32;
    c.lr = c.critic_lr = d == Difficulty::kMedium ? r.medium_lr : r.hard_lr;
    c.bc_weight = d == Difficulty::kMedium ? r.medium_bc : r.hard_bc;
    c.grad_clip = 0.0;
    c.combined = true;
  }
  if (method == Method::kBcDc) {
    c.lr = 1e-3;
    c.combined = false;
    c.bc_weight = 1.0;
  }
  return c;
}

Status ValidateTrainerConfig(const TrainerConfig& c) {
  auto positive = [](const char* field, double v) -> Status {
    if (!(v > 0)) return InvalidArgumentError(std::string(field) + " must be > 0");
    return Status::Ok();
  };
  RETURN_IF_ERROR(positive("num_envs", c.num_envs));
  RETURN_IF_ERROR(positive("rollout_steps", c.rollout_steps));
  RETURN_IF_ERROR(positive("segment_length", c.segment_length));
  RETURN_IF_ERROR(positive("iterations", c.iterations + 1));
  RETURN_IF_ERROR(positive("epochs", c.epochs));
  RETURN_IF_ERROR(positive("minibatch_segments", c.minibatch_segments));
  RETURN_IF_ERROR(positive("lr", c.lr));
  RETURN_IF_ERROR(positive("bc_minibatch", c.bc_minibatch));
  RETURN_IF_ERROR(positive("discriminator_minibatch", c.discriminator_minibatch));
  RETURN_IF_ERROR(positive("eval_episodes", c.eval_episodes));
  RETURN_IF_ERROR(positive("eval_every", c.eval_every));
  if (c.critic_lr < 0) return InvalidArgumentError("critic_lr must be >= 0");
  if (c.gamma < 0 || c.gamma > 1) return InvalidArgumentError("gamma must be in [0, 1]");
  if (c.gae_lambda < 0 || c.gae_lambda > 1)
    return InvalidArgumentError("gae_lambda must be in [0, 1]");
  if (c.bc_weight < 0) return InvalidArgumentError("bc_weight must be >= 0");
  if (c.grad_clip < 0) return InvalidArgumentError("grad_clip must be >= 0");
  return ValidateModelConfig(c.model);
}

}  // namespace mixture::learner
