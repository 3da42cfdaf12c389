#include "model/module_weights.h"
#include "actor/policy_probe.h"

#include <torch/torch.h>

#include "checkpoint.pb.h"
#include "common/rng.h"
#include "common/text_proto.h"
#include "model/team_policy.h"
#include "core/trainer_config.h"
#include "model/weights_file.h"

namespace mixture::actor {
namespace {

// Rows of a float tensor [R, C] as vectors.
std::vector<std::vector<float>> Rows(const torch::Tensor& x) {
  const torch::Tensor c = x.to(torch::kFloat).contiguous();
  std::vector<std::vector<float>> rows(c.size(0));
  const float* p = c.data_ptr<float>();
  for (auto& row : rows) {
    row.assign(p, p + c.size(1));
    p += c.size(1);
  }
  return rows;
}

// Inverse-CDF draw from softmax(logits) [K].
int32_t Draw(const torch::Tensor& logits, Rng& rng) {
  const torch::Tensor p = torch::softmax(logits.to(torch::kDouble), -1).contiguous();
  const double* probs = p.data_ptr<double>();
  const int64_t k = p.size(0);
  double u = rng.Uniform();
  for (int64_t i = 0; i + 1 < k; ++i) {
    u -= probs[i];
    if (u < 0) return static_cast<int32_t>(i);
  }
  return static_cast<int32_t>(k - 1);
}

}  // namespace

StatusOr<PolicyCheckpoint> LoadPolicyCheckpoint(const std::string& dir) {
  proto::CheckpointManifest manifest;
  RETURN_IF_ERROR(LoadTextProto(dir + "/manifest.pbtxt", &manifest));
  ASSIGN_OR_RETURN(const core::TrainerConfig config,
                   core::CheckpointTrainerConfig(manifest.config(), dir + "/manifest.pbtxt"));
  PolicyCheckpoint c;
  ASSIGN_OR_RETURN(c.spec, core::MakeEnvSpec(config.preset));
  ASSIGN_OR_RETURN(c.weights, model::ReadWeightsFile(dir + "/weights.bin"));
  c.preset = config.preset;
  c.method = core::MethodName(config.method);
  c.model = config.model;
  c.iteration = manifest.iteration();
  return c;
}

struct PolicyProbe::Impl {
  Impl(std::shared_ptr<const core::EnvSpec> s, const core::ModelConfig& model, uint64_t seed)
      : spec(std::move(s)), policy(*spec, model, 0), rng(seed) {
    policy.eval();
    policy.Seed(Rng::DeriveSeed(seed, 1));
    hidden = policy.InitialHidden(1);
  }
  void SampleClass(const model::PolicyOutput& out, int c, ProbeStep* step);
  void Communication(const model::PolicyOutput& out, ProbeStep* step);

  std::shared_ptr<const core::EnvSpec> spec;
  model::TeamPolicy policy;
  Rng rng;
  torch::Tensor hidden;  // [1, N, H]
};

PolicyProbe::PolicyProbe(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
PolicyProbe::~PolicyProbe() = default;

StatusOr<std::unique_ptr<PolicyProbe>> PolicyProbe::Create(
    std::shared_ptr<const core::EnvSpec> spec, const core::ModelConfig& model,
    const core::FlatWeights& weights, uint64_t seed) {
  RETURN_IF_ERROR(core::ValidateModelConfig(model));
  std::unique_ptr<PolicyProbe> probe(
      new PolicyProbe(std::make_unique<Impl>(std::move(spec), model, seed)));
  RETURN_IF_ERROR(probe->SetWeights(weights));
  return probe;
}

const core::ModelConfig& PolicyProbe::model() const { return impl_->policy.config(); }
const core::EnvSpec& PolicyProbe::spec() const { return *impl_->spec; }
int PolicyProbe::team_obs_size() const { return impl_->policy.layout().team_obs_size(); }

Status PolicyProbe::SetWeights(const core::FlatWeights& weights) {
  return model::UnflattenModule(weights, impl_->policy);
}

void PolicyProbe::Reset() { impl_->hidden = impl_->policy.InitialHidden(1); }

ProbeStep PolicyProbe::Step(const float* obs) {
  torch::NoGradGuard no_grad;
  const int64_t f = team_obs_size();
  const torch::Tensor o = torch::from_blob(const_cast<float*>(obs), {1, 1, f}).clone();
  const model::PolicyOutput out = impl_->policy.Forward(o, impl_->hidden);
  impl_->hidden = out.hidden;
  ProbeStep step;
  for (int c = 0; c < impl_->policy.layout().num_classes(); ++c) impl_->SampleClass(out, c, &step);
  impl_->Communication(out, &step);
  return step;
}

void PolicyProbe::Impl::SampleClass(const model::PolicyOutput& out, int c, ProbeStep* step) {
  const core::ClassLayout& cl = policy.layout().cls(c);
  const int k = policy.layout().comm_size();
  const torch::Tensor logits = out.logits[c].reshape({cl.count, cl.num_logits});
  for (int i = 0; i < cl.count; ++i) {
    if (k > 0) step->messages.push_back(Draw(logits[i].narrow(0, 0, k), rng));
    step->actions.push_back(Draw(logits[i].narrow(0, k, cl.num_actions), rng));
  }
}

void PolicyProbe::Impl::Communication(const model::PolicyOutput& out, ProbeStep* step) {
  const core::ModelConfig& config = policy.config();
  const int64_t n = policy.layout().num_agents();
  // Class blocks are contiguous in env order, so the concatenation is the env order (§5.5).
  const torch::Tensor z = torch::cat(out.embeddings, 2).reshape({n, -1});  // [N, H]
  if (config.comm == core::CommKind::kAttention) {
    model::MultiHeadAttention& mha = policy.comm_attention();
    const torch::Tensor q = mha->SplitHeads(mha->Project(z, 0) * mha->scale());  // [h, N, d]
    const torch::Tensor keys = mha->SplitHeads(mha->Project(z, 1));
    const torch::Tensor w = torch::softmax(torch::matmul(q, keys.transpose(-2, -1)), -1);
    step->attention = Rows(w.mean(0));
  }
  if (config.comm != core::CommKind::kNone) {
    step->message_vectors = Rows(z);
  } else if (config.comm_size > 0) {
    std::vector<torch::Tensor> probs;
    for (int c = 0; c < policy.layout().num_classes(); ++c) {
      const core::ClassLayout& cl = policy.layout().cls(c);
      probs.push_back(
          torch::softmax(out.logits[c].reshape({cl.count, cl.num_logits}).narrow(1, 0, config.comm_size), -1));
    }
    step->message_vectors = Rows(torch::cat(probs, 0));
  }
}

}  // namespace mixture::actor
