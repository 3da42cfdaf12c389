#include "tests/fuzz/state_file_models.h"

#include <torch/torch.h>

#include <numeric>
#include <vector>

#include "common/file_util.h"
#include "common/logging.h"
#include "core/trainer_config.h"
#include "learner/state_files.h"

namespace mixture::fuzz {
namespace {

std::vector<torch::Tensor> PolicyParameters(const model::TeamPolicy& policy) {
  std::vector<torch::Tensor> out = policy.core_parameters();
  for (const auto& p : policy.comm_parameters()) out.push_back(p);
  for (const auto& p : policy.reverse_parameters()) out.push_back(p);
  return out;
}

// One Adam step with every gradient 1: each parameter gets a step count and moments.
void StepOnce(learner::Adam& opt) {
  for (const torch::Tensor& p : opt.params()) p.mutable_grad() = torch::ones_like(p);
  opt.EnsureState();
  opt.Step();
}

template <typename T>
torch::Tensor Values(std::vector<T> v, torch::Dtype dtype) {
  return torch::tensor(v, dtype);
}

torch::Tensor Scalar(int64_t v) { return torch::tensor({v}, torch::kInt64); }

// state.pt as WriteState writes it: the reward normaliser (one stream per agent), the
// discriminator's order over 12 expert steps and its cursor, counters, the BC sampler (2 episodes).
void WriteState(const StateFileModels& m, torch::serialize::OutputArchive& ar) {
  const size_t n = static_cast<size_t>(m.spec->num_agents());
  ar.write("norm_acc", Values(std::vector<double>(n, 0.5), torch::kFloat64));
  ar.write("norm_count", Values(std::vector<int64_t>(n, 3), torch::kInt64));
  ar.write("norm_mean", Values(std::vector<double>(n, 0.25), torch::kFloat64));
  ar.write("norm_m2", Values(std::vector<double>(n, 1.0), torch::kFloat64));
  std::vector<int64_t> order(12);
  std::iota(order.rbegin(), order.rend(), 0);
  ar.write("demo_order", Values(order, torch::kInt64));
  ar.write("demo_ptr", Scalar(5));
  ar.write("demo_episodes", Scalar(2));
  ar.write("iteration", Scalar(1));
  ar.write("version", Scalar(1));
  ar.write("bc_cursor", Values(std::vector<int32_t>{0, 3}, torch::kInt32));
  ar.write("bc_hidden", Values(std::vector<float>(2 * n * 8, 0.125f), torch::kFloat32));
  ar.write("bc_epochs", Scalar(0));
}

}  // namespace

StateFileModels::StateFileModels(std::shared_ptr<const core::EnvSpec> s,
                                 const core::ModelConfig& model)
    : spec(std::move(s)),
      policy(*spec, model, 11),
      critic(*spec, model, 12),
      discriminator(*spec, model, 14),
      policy_opt(PolicyParameters(policy), 1e-3),
      critic_opt(critic.parameters(), 1e-3),
      discriminator_opt(discriminator.parameters(), 1e-3) {}

std::unique_ptr<StateFileModels> MakeStateFileModels() {
  auto config = core::ReferenceTrainerConfig("pp_easy", core::Method::kMixture);
  auto spec = core::MakeEnvSpec("pp_easy");
  MIXTURE_CHECK(config.ok() && spec.ok());
  core::ModelConfig model = config->model;
  model.hidden = 8;
  model.discriminator_width = 8;
  MIXTURE_CHECK(model.discriminator != core::DiscriminatorKind::kNone);
  return std::make_unique<StateFileModels>(*spec, model);
}

void WriteStateFile(const StateFileModels& m, int file, torch::serialize::OutputArchive& ar) {
  switch (file) {
    case 0: return m.policy.save(ar);
    case 1: return m.critic.save(ar);
    case 2: return m.discriminator.save(ar);
    case 3: return m.policy_opt.Save(ar);
    case 4: return m.critic_opt.Save(ar);
    case 5: return m.discriminator_opt.Save(ar);
    default: return WriteState(m, ar);
  }
}

Status WriteStateFileSeeds(StateFileModels& m, const std::string& dir) {
  RETURN_IF_ERROR(MakeDirs(dir));
  for (learner::Adam* opt : {&m.policy_opt, &m.critic_opt, &m.discriminator_opt}) StepOnce(*opt);
  for (int file = 0; file < kNumStateFiles; ++file) {
    RETURN_IF_ERROR(learner::WriteArchive(
        dir, kStateFileNames[file], [&](torch::serialize::OutputArchive& ar) { WriteStateFile(m, file, ar); },
        nullptr));
  }
  return Status::Ok();
}

}  // namespace mixture::fuzz
