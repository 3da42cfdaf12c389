#include "model/team_policy.h"

#include "common/logging.h"
#include "common/rng.h"

namespace mixture::model {
namespace {

constexpr double kHeadShrink = 0.01;

void Append(std::vector<torch::Tensor>& out, const std::vector<torch::Tensor>& more) {
  out.insert(out.end(), more.begin(), more.end());
}

}  // namespace

TeamPolicy::TeamPolicy(const core::EnvSpec& spec, const core::ModelConfig& config, uint64_t seed)
    : config_(config),
      layout_(spec, config.comm_size),
      hidden_(config.hidden),
      permuter_(layout_, config.permute_within_classes, Rng::DeriveSeed(seed, 0)),
      generator_(at::make_generator<at::CPUGeneratorImpl>(Rng::DeriveSeed(seed, 1))) {
  MIXTURE_CHECK(core::ValidateModelConfig(config).ok());
  const int64_t h = hidden_;
  const int64_t head_in = config.comm == core::CommKind::kFullyConnected ? layout_.num_agents() * h : h;
  for (int c = 0; c < layout_.num_classes(); ++c) {
    const core::ClassLayout& cl = layout_.cls(c);
    ClassNet net;
    net.encoder = register_module(cl.name + "_encoder", torch::nn::Linear(cl.obs_size, h));
    net.gru = register_module(cl.name + "_gru", torch::nn::GRU(torch::nn::GRUOptions(h, h)));
    net.head = register_module(cl.name + "_head", torch::nn::Linear(head_in, cl.num_logits));
    ShrinkWeight(net.head, kHeadShrink);
    nets_.push_back(net);
  }
  if (config.comm == core::CommKind::kAttention) {
    attention_ = register_module("comm_attention", MultiHeadAttention(h, config.comm_heads));
    if (config.comm_layer_norm) {
      norm_ = register_module("comm_norm", torch::nn::LayerNorm(torch::nn::LayerNormOptions({h}).eps(1e-5)));
    }
  }
  if (config.mim == core::MimKind::kMlp) {
    reverse_ = register_module(
        "mim", std::make_shared<MlpReverseModel>(layout_, hidden_, config.permute_within_classes,
                                                 Rng::DeriveSeed(seed, 2)));
  } else if (config.mim == core::MimKind::kAttention) {
    reverse_ = register_module("mim", std::make_shared<AttentionReverseModel>(
                                          layout_, hidden_, config.reverse_heads, config.mim_include_self));
  }
}

TeamPolicy::~TeamPolicy() = default;

void TeamPolicy::Seed(uint64_t seed) {
  permuter_.Seed(Rng::DeriveSeed(seed, 0));
  generator_.set_current_seed(Rng::DeriveSeed(seed, 1));
  if (auto* mlp = dynamic_cast<MlpReverseModel*>(reverse_.get())) {
    mlp->Seed(Rng::DeriveSeed(seed, 2));
  }
}

std::pair<torch::Tensor, torch::Tensor> TeamPolicy::Recur(int c, const torch::Tensor& obs,
                                                          const torch::Tensor& h0) {
  const int64_t t = obs.size(0), b = obs.size(1), n = obs.size(2);
  const torch::Tensor x = torch::relu(nets_[c].encoder->forward(obs)).reshape({t, b * n, hidden_});
  auto [y, h_last] = nets_[c].gru->forward(x, h0.reshape({1, b * n, hidden_}));
  return {y.view({t, b, n, hidden_}), h_last.view({b, n, hidden_})};
}

PolicyOutput TeamPolicy::Forward(const torch::Tensor& obs, const torch::Tensor& hidden) {
  MIXTURE_CHECK(obs.dim() == 3 && obs.size(2) == layout_.team_obs_size());
  MIXTURE_CHECK(hidden.dim() == 3 && hidden.size(0) == obs.size(1) &&
                hidden.size(1) == layout_.num_agents() && hidden.size(2) == hidden_);
  PolicyOutput out;
  std::vector<torch::Tensor> finals;
  for (int c = 0; c < layout_.num_classes(); ++c) {
    const core::ClassLayout& cl = layout_.cls(c);
    auto [z, h_last] =
        Recur(c, ClassObservation(layout_, obs, c), hidden.narrow(1, cl.first_agent, cl.count));
    out.embeddings.push_back(z);
    finals.push_back(h_last);
  }
  out.hidden = finals.size() == 1 ? finals[0] : torch::cat(finals, 1);
  out.logits = Heads(out.embeddings);
  return out;
}

std::vector<torch::Tensor> TeamPolicy::Heads(const std::vector<torch::Tensor>& z) {
  std::vector<torch::Tensor> logits;
  if (config_.comm == core::CommKind::kNone) {
    for (int c = 0; c < layout_.num_classes(); ++c) logits.push_back(nets_[c].head->forward(z[c]));
  } else if (config_.comm == core::CommKind::kAttention) {
    // Y = LayerNorm(Z + ReLU(MHA(Z, Z, Z))) over all N agents of each (t, b) (§5.5); without
    // the LayerNorm (comm_layer_norm false) Y = Z + ReLU(MHA(Z, Z, Z)).
    const torch::Tensor all = torch::cat(z, 2);
    torch::Tensor y = all + torch::relu(attention_->forward(all));
    if (norm_) y = norm_->forward(y);
    for (int c = 0; c < layout_.num_classes(); ++c) {
      const core::ClassLayout& cl = layout_.cls(c);
      logits.push_back(nets_[c].head->forward(y.narrow(2, cl.first_agent, cl.count)));
    }
  } else {
    const torch::Tensor z_flat = FlattenClasses(z);
    for (int c = 0; c < layout_.num_classes(); ++c) {
      logits.push_back(nets_[c].head->forward(FullyConnectedInputs(z_flat, c)));
    }
  }
  return logits;
}

torch::Tensor TeamPolicy::FullyConnectedInputs(const torch::Tensor& z_flat, int c) {
  const core::ClassLayout& cl = layout_.cls(c);
  std::vector<int64_t> index;
  for (int i = cl.first_agent; i < cl.first_agent + cl.count; ++i) {
    for (int j : permuter_.DrawOthers(i))
      AppendRange(index, static_cast<int64_t>(j) * hidden_, hidden_);
    AppendRange(index, static_cast<int64_t>(i) * hidden_, hidden_);
  }
  return GatherFeatures(z_flat, index, cl.count);
}

torch::Tensor TeamPolicy::SampleCategorical(const torch::Tensor& logits) {
  const torch::Tensor probs = torch::softmax(logits, -1).reshape({-1, logits.size(-1)});
  std::vector<int64_t> sizes = logits.sizes().vec();
  sizes.pop_back();
  return torch::multinomial(probs, 1, /*replacement=*/false, generator_).view(sizes);
}

SampledActions TeamPolicy::Sample(const torch::Tensor& obs, const torch::Tensor& hidden) {
  torch::NoGradGuard no_grad;
  MIXTURE_CHECK(obs.dim() == 2);
  PolicyOutput out = Forward(obs.unsqueeze(0), hidden);
  const int k = layout_.comm_size();
  std::vector<torch::Tensor> actions, messages;
  for (int c = 0; c < layout_.num_classes(); ++c) {
    const torch::Tensor logits = out.logits[c].squeeze(0);  // [B, n_c, A_c]
    actions.push_back(SampleCategorical(logits.narrow(-1, k, layout_.cls(c).num_actions)));
    if (k > 0) messages.push_back(SampleCategorical(logits.narrow(-1, 0, k)));
  }
  SampledActions s;
  s.actions = torch::cat(actions, -1);
  if (k > 0) s.messages = torch::cat(messages, -1);
  s.log_probs =
      LogProb(out.logits, s.actions.unsqueeze(0), k > 0 ? s.messages.unsqueeze(0) : torch::Tensor())
          .squeeze(0);
  s.hidden = out.hidden;
  return s;
}

torch::Tensor TeamPolicy::LogProb(const std::vector<torch::Tensor>& logits,
                                  const torch::Tensor& actions,
                                  const torch::Tensor& messages) const {
  const int k = layout_.comm_size();
  MIXTURE_CHECK(messages.defined() == (k > 0));
  auto pick = [](const torch::Tensor& l, const torch::Tensor& index) {
    return torch::log_softmax(l, -1).gather(-1, index.unsqueeze(-1)).squeeze(-1);
  };
  std::vector<torch::Tensor> out;
  for (int c = 0; c < layout_.num_classes(); ++c) {
    const core::ClassLayout& cl = layout_.cls(c);
    torch::Tensor lp =
        pick(logits[c].narrow(-1, k, cl.num_actions), actions.narrow(-1, cl.first_agent, cl.count));
    if (k > 0) {
      lp = lp + pick(logits[c].narrow(-1, 0, k), messages.narrow(-1, cl.first_agent, cl.count));
    }
    out.push_back(lp);
  }
  return out.size() == 1 ? out[0] : torch::cat(out, -1);
}

torch::Tensor TeamPolicy::MimLoss(const PolicyOutput& out, const torch::Tensor& mask) {
  if (!reverse_) return torch::zeros({});
  const std::vector<torch::Tensor> predicted = reverse_->Predict(out.logits, out.embeddings);
  torch::Tensor loss = torch::zeros({});
  for (size_t c = 0; c < predicted.size(); ++c) {
    const torch::Tensor target =
        config_.mim_detach_target ? out.embeddings[c].detach() : out.embeddings[c];
    const torch::Tensor sq = (predicted[c] - target).pow(2).mean(-1);  // [T, B, n_c]
    loss = loss + MaskedMean(sq, mask).sum();
  }
  return loss * config_.lambda_mim;
}

torch::Tensor TeamPolicy::InitialHidden(int64_t batch) const {
  return torch::zeros({batch, static_cast<int64_t>(layout_.num_agents()), hidden_});
}

std::vector<torch::Tensor> TeamPolicy::core_parameters() const {
  std::vector<torch::Tensor> out;
  for (const ClassNet& net : nets_) {
    Append(out, net.encoder->parameters());
    Append(out, net.gru->parameters());
    Append(out, net.head->parameters());
  }
  return out;
}

std::vector<torch::Tensor> TeamPolicy::comm_parameters() const {
  std::vector<torch::Tensor> out;
  if (attention_) Append(out, attention_->parameters());
  if (norm_) Append(out, norm_->parameters());
  return out;
}

std::vector<torch::Tensor> TeamPolicy::reverse_parameters() const {
  return reverse_ ? reverse_->parameters() : std::vector<torch::Tensor>();
}

MlpReverseModel* TeamPolicy::mlp_reverse_model() const {
  return dynamic_cast<MlpReverseModel*>(reverse_.get());
}

AttentionReverseModel* TeamPolicy::attention_reverse_model() const {
  return dynamic_cast<AttentionReverseModel*>(reverse_.get());
}

}  // namespace mixture::model
