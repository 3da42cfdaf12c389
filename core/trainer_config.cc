#include "core/trainer_config.h"

#include <cmath>
#include <cstdio>
#include <map>

#include "config.pb.h"
#include "core/env_spec.h"

namespace mixture::core {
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
  auto spec = core::MakeEnvSpec(preset);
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
    c.iterations = 250;  // BC epochs
    c.lr = 1e-3;
    c.critic_lr = 0.0;   // §8.3: the critic is not trained
    c.combined = false;
    c.bc_weight = 1.0;
  }
  if (preset == "fc_medium") c.demo_n_fires = 2;
  if (preset == "fc_hard") c.demo_n_fires = 3, c.demo_max_steps = 800;
  return c;
}

namespace {

// An integer size in [lo, hi] (docs/config.md lists the bounds).
Status InRange(const char* field, int64_t v, int64_t lo, int64_t hi) {
  if (v < lo || v > hi) {
    return InvalidArgumentError(std::string(field) + " must be in [" + std::to_string(lo) + ", " +
                                std::to_string(hi) + "], got " + std::to_string(v));
  }
  return Status::Ok();
}

// A finite number in [lo, hi]; `open_lo` excludes lo.
Status FiniteIn(const char* field, double v, double lo, double hi, bool open_lo = false) {
  if (!std::isfinite(v) || v < lo || v > hi || (open_lo && v == lo)) {
    char range[64];
    std::snprintf(range, sizeof(range), "%s%g, %g]", open_lo ? "(" : "[", lo, hi);
    return InvalidArgumentError(std::string(field) + " must be a finite number in " + range + ", got " +
                                std::to_string(v));
  }
  return Status::Ok();
}

// A field that only the attention communication (or reverse model) has, set without it.
Status OnlyWith(const char* field, const char* needs, const char* what, const char* got) {
  return InvalidArgumentError(std::string(field) + " is for " + needs + " 'attention' only, got " + needs + " '" +
                              got + "' (" + what + ")");
}

// The architecture fields of `p` over the method's reference model in `c` (proto fields
// docs: common/proto/config.proto).
Status ApplyArchitecture(const proto::TrainConfig& p, TrainerConfig* c) {
  ModelConfig& m = c->model;
  if (p.has_comm()) {
    ASSIGN_OR_RETURN(m.comm, ParseCommKind(p.comm(), "comm"));
  }
  if (p.has_reverse_model()) {
    ASSIGN_OR_RETURN(m.mim, ParseMimKind(p.reverse_model(), "reverse_model"));
    if (!p.has_lambda_mim()) {
      const bool easy = DifficultyOf(c->preset) == Difficulty::kEasy;
      const double reference = ReferenceModelConfig(c->method, easy).lambda_mim;
      const double mixture = ReferenceModelConfig(Method::kMixture, easy).lambda_mim;
      m.lambda_mim = m.mim == MimKind::kNone ? 0.0 : reference > 0 ? reference : mixture;
    }
  }
  const char* comm = CommKindName(m.comm);
  const char* reverse = MimKindName(m.mim);
  const bool attention_comm = m.comm == CommKind::kAttention, attention_reverse = m.mim == MimKind::kAttention;
  if (p.has_comm_heads() && !attention_comm) return OnlyWith("comm_heads", "comm", "no attention to split into heads", comm);
  if (p.has_comm_layer_norm() && !attention_comm) return OnlyWith("comm_layer_norm", "comm", "no attention block", comm);
  if (p.has_reverse_heads() && !attention_reverse) {
    return OnlyWith("reverse_heads", "reverse_model", "no reverse attention", reverse);
  }
  if (p.has_comm_heads()) m.comm_heads = p.comm_heads();
  if (p.has_comm_layer_norm()) m.comm_layer_norm = p.comm_layer_norm();
  if (p.has_reverse_heads()) m.reverse_heads = p.reverse_heads();
  return Status::Ok();
}

}  // namespace

EnvOptions DemoEnvOptions(const TrainerConfig& c) {
  EnvOptions o;
  o.n_fires = c.demo_n_fires;
  o.max_steps = c.demo_max_steps;
  return o;
}

Status ValidateTrainerConfig(const TrainerConfig& c) {
  // Sizes: bounded so that a typo cannot exhaust memory before the first iteration.
  RETURN_IF_ERROR(InRange("num_envs", c.num_envs, 1, 4096));
  RETURN_IF_ERROR(InRange("rollout_steps", c.rollout_steps, 1, 1 << 22));
  RETURN_IF_ERROR(InRange("segment_length", c.segment_length, 1, 1024));
  RETURN_IF_ERROR(InRange("iterations", c.iterations, 0, 10000000));
  RETURN_IF_ERROR(InRange("epochs", c.epochs, 1, 1000));
  RETURN_IF_ERROR(InRange("minibatch_segments", c.minibatch_segments, 1, 1 << 16));
  RETURN_IF_ERROR(InRange("bc_minibatch", c.bc_minibatch, 1, 1 << 16));
  RETURN_IF_ERROR(InRange("bc_offline_minibatch", c.bc_offline_minibatch, 1, 1 << 16));
  RETURN_IF_ERROR(InRange("discriminator_minibatch", c.discriminator_minibatch, 1, 1 << 20));
  RETURN_IF_ERROR(InRange("eval_episodes", c.eval_episodes, 1, 100000));
  RETURN_IF_ERROR(InRange("eval_every", c.eval_every, 1, 10000000));
  RETURN_IF_ERROR(InRange("final_repeats", c.final_repeats, 1, 1000));
  RETURN_IF_ERROR(InRange("demo_steps", c.demo_steps, 1, int64_t{1} << 30));
  RETURN_IF_ERROR(InRange("demo_n_fires", c.demo_n_fires, 0, 64));
  RETURN_IF_ERROR(InRange("demo_max_steps", c.demo_max_steps, 0, 100000));
  if (c.demo_n_fires != 0 || c.demo_max_steps != 0) {
    auto demo_env = MakeEnvSpec(c.preset, DemoEnvOptions(c));
    if (!demo_env.ok()) {
      return InvalidArgumentError("demo_n_fires / demo_max_steps: " + demo_env.status().message());
    }
  }
  RETURN_IF_ERROR(InRange("update_threads", c.update_threads, 1, 64));
  // Rates and weights: finite, in the ranges that make sense.
  RETURN_IF_ERROR(FiniteIn("lr", c.lr, 0, 1, /*open_lo=*/true));
  RETURN_IF_ERROR(FiniteIn("critic_lr", c.critic_lr, 0, 1));
  RETURN_IF_ERROR(FiniteIn("discriminator_lr", c.discriminator_lr, 0, 1, /*open_lo=*/true));
  RETURN_IF_ERROR(FiniteIn("gamma", c.gamma, 0, 1));
  RETURN_IF_ERROR(FiniteIn("gae_lambda", c.gae_lambda, 0, 1));
  RETURN_IF_ERROR(FiniteIn("clip", c.clip, 0, 10, /*open_lo=*/true));
  RETURN_IF_ERROR(FiniteIn("value_coef", c.value_coef, 0, 1000));
  RETURN_IF_ERROR(FiniteIn("grad_clip", c.grad_clip, 0, 1e6));
  RETURN_IF_ERROR(FiniteIn("bc_weight", c.bc_weight, 0, 1000));
  RETURN_IF_ERROR(ValidateModelConfig(c.model));
  RETURN_IF_ERROR(ValidateArchitecture(c.model));
  if (c.method == Method::kBcDc && c.model.mim != MimKind::kNone) {
    return InvalidArgumentError(std::string("reverse_model '") + MimKindName(c.model.mim) +
                                "' needs PPO (its loss is part of the PPO step), but method bc_dc trains by offline BC "
                                "only; use reverse_model 'none'");
  }
  return Status::Ok();
}

StatusOr<TrainerConfig> CheckpointTrainerConfig(const proto::TrainConfig& recorded,
                                                const std::string& manifest_path) {
  auto config = ResolveTrainerConfig(recorded, "", "");
  Status st = config.ok() ? ValidateTrainerConfig(*config) : config.status();
  if (!st.ok()) return Status(st.code(), manifest_path + ": config: " + st.message());
  return config;
}

StatusOr<TrainerConfig> ResolveTrainerConfig(const proto::TrainConfig& p,
                                             const std::string& preset_flag,
                                             const std::string& method_flag) {
  const std::string preset = !preset_flag.empty() ? preset_flag : p.preset();
  const std::string method_name = !method_flag.empty() ? method_flag : p.method();
  if (preset.empty()) return InvalidArgumentError("preset is required (--preset or config preset)");
  if (method_name.empty()) return InvalidArgumentError("method is required (--method or config method)");
  ASSIGN_OR_RETURN(Method method, ParseMethod(method_name));
  ASSIGN_OR_RETURN(TrainerConfig c, ReferenceTrainerConfig(preset, method));
#define MIXTURE_APPLY(field, target) \
  if (p.has_##field()) c.target = p.field()
  MIXTURE_APPLY(iterations, iterations);
  MIXTURE_APPLY(num_envs, num_envs);
  MIXTURE_APPLY(rollout_steps, rollout_steps);
  MIXTURE_APPLY(segment_length, segment_length);
  MIXTURE_APPLY(epochs, epochs);
  MIXTURE_APPLY(minibatch_segments, minibatch_segments);
  if (p.has_lr()) c.lr = c.critic_lr = p.lr();
  MIXTURE_APPLY(critic_lr, critic_lr);
  MIXTURE_APPLY(gamma, gamma);
  MIXTURE_APPLY(gae_lambda, gae_lambda);
  MIXTURE_APPLY(clip, clip);
  MIXTURE_APPLY(grad_clip, grad_clip);
  MIXTURE_APPLY(bc_weight, bc_weight);
  MIXTURE_APPLY(bc_minibatch, bc_minibatch);
  MIXTURE_APPLY(discriminator_lr, discriminator_lr);
  MIXTURE_APPLY(hidden, model.hidden);
  MIXTURE_APPLY(lambda_mim, model.lambda_mim);
  MIXTURE_APPLY(mim_include_self, model.mim_include_self);
  MIXTURE_APPLY(mim_detach_target, model.mim_detach_target);
  MIXTURE_APPLY(permute_within_classes, model.permute_within_classes);
  MIXTURE_APPLY(q2_untrained_comm_modules, q2_untrained_comm_modules);
  MIXTURE_APPLY(q3_bc_hidden_from_ppo, q3_bc_hidden_from_ppo);
  MIXTURE_APPLY(q6_first_std_is_mean, q6_first_std_is_mean);
  MIXTURE_APPLY(eval_every, eval_every);
  MIXTURE_APPLY(eval_episodes, eval_episodes);
  MIXTURE_APPLY(final_repeats, final_repeats);
  MIXTURE_APPLY(seed, seed);
  MIXTURE_APPLY(demo_file, demo_file);
  MIXTURE_APPLY(demo_steps, demo_steps);
  MIXTURE_APPLY(demo_n_fires, demo_n_fires);
  MIXTURE_APPLY(demo_max_steps, demo_max_steps);
  MIXTURE_APPLY(combined, combined);
  MIXTURE_APPLY(fused_update, fused_update);
  MIXTURE_APPLY(update_threads, update_threads);
#undef MIXTURE_APPLY
  RETURN_IF_ERROR(ApplyArchitecture(p, &c));
  c.model.fused_sampling = c.fused_update;
  return c;
}

void ToProto(const TrainerConfig& c, proto::TrainConfig* p) {
  p->Clear();
  p->set_preset(c.preset);
  p->set_method(MethodName(c.method));
  p->set_iterations(c.iterations);
  p->set_num_envs(c.num_envs);
  p->set_rollout_steps(c.rollout_steps);
  p->set_segment_length(c.segment_length);
  p->set_epochs(c.epochs);
  p->set_minibatch_segments(c.minibatch_segments);
  p->set_lr(c.lr);
  p->set_critic_lr(c.critic_lr);
  p->set_gamma(c.gamma);
  p->set_gae_lambda(c.gae_lambda);
  p->set_clip(c.clip);
  p->set_grad_clip(c.grad_clip);
  p->set_bc_weight(c.bc_weight);
  p->set_bc_minibatch(c.bc_minibatch);
  p->set_discriminator_lr(c.discriminator_lr);
  p->set_hidden(c.model.hidden);
  p->set_lambda_mim(c.model.lambda_mim);
  p->set_mim_include_self(c.model.mim_include_self);
  p->set_mim_detach_target(c.model.mim_detach_target);
  p->set_permute_within_classes(c.model.permute_within_classes);
  p->set_q2_untrained_comm_modules(c.q2_untrained_comm_modules);
  p->set_q3_bc_hidden_from_ppo(c.q3_bc_hidden_from_ppo);
  p->set_q6_first_std_is_mean(c.q6_first_std_is_mean);
  p->set_eval_every(c.eval_every);
  p->set_eval_episodes(c.eval_episodes);
  p->set_final_repeats(c.final_repeats);
  p->set_seed(c.seed);
  p->set_demo_file(c.demo_file);
  p->set_demo_steps(c.demo_steps);
  p->set_demo_n_fires(c.demo_n_fires);
  p->set_demo_max_steps(c.demo_max_steps);
  p->set_combined(c.combined);
  p->set_fused_update(c.fused_update);
  p->set_update_threads(c.update_threads);
  p->set_comm(CommKindName(c.model.comm));
  p->set_reverse_model(MimKindName(c.model.mim));
  if (c.model.comm == CommKind::kAttention) {
    p->set_comm_heads(c.model.comm_heads);
    p->set_comm_layer_norm(c.model.comm_layer_norm);
  }
  if (c.model.mim == MimKind::kAttention) p->set_reverse_heads(c.model.reverse_heads);
}

bool NeedsDemos(const TrainerConfig& c) {
  return c.model.discriminator != DiscriminatorKind::kNone || c.method == Method::kBcDc ||
         (c.combined && c.bc_weight > 0);
}

}  // namespace mixture::core
