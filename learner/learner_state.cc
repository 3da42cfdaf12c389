// Learner checkpoints: models and optimisers through LibTorch archives, the rest (normaliser,
// discriminator demo cursor, BC cursors and hidden states, counters) as tensors in state.pt.
#include <torch/torch.h>

#include "common/file_util.h"
#include "learner/learner.h"
#include "learner/learner_impl.h"

namespace mixture::learner {
namespace {

template <typename T>
torch::Tensor ToTensor(const std::vector<T>& v, torch::Dtype dtype) {
  return torch::tensor(std::vector<T>(v), dtype);
}

template <typename T>
std::vector<T> FromTensor(const torch::Tensor& t) {
  const torch::Tensor c = t.contiguous();
  return std::vector<T>(c.data_ptr<T>(), c.data_ptr<T>() + c.numel());
}

torch::Tensor Scalar(int64_t v) { return torch::tensor({v}, torch::kInt64); }

void SaveModule(const torch::nn::Module& m, const std::string& path) {
  torch::serialize::OutputArchive ar;
  m.save(ar);
  ar.save_to(path);
}

void LoadModule(torch::nn::Module& m, const std::string& path) {
  torch::serialize::InputArchive ar;
  ar.load_from(path);
  m.load(ar);
}

torch::Tensor Read(torch::serialize::InputArchive& ar, const char* key) {
  torch::Tensor t;
  ar.read(key, t);
  return t;
}

// The models and optimisers of `dir` (the optimisers' per-parameter states are replaced).
void LoadModels(TrainingState& s, const std::string& dir) {
  LoadModule(s.policy, dir + "/policy.pt");
  LoadModule(s.critic, dir + "/critic.pt");
  if (s.discriminator) LoadModule(*s.discriminator, dir + "/discriminator.pt");
  torch::load(*s.policy_opt, dir + "/policy_opt.pt");
  if (s.critic_opt) torch::load(*s.critic_opt, dir + "/critic_opt.pt");
  if (s.discriminator_opt) torch::load(*s.discriminator_opt, dir + "/discriminator_opt.pt");
  s.adam_states_ready = false;
}

Status LoadNormalizer(torch::serialize::InputArchive& ar, RewardNormalizer* normalizer) {
  RewardNormalizer::State ns;
  ns.accumulator = FromTensor<double>(Read(ar, "norm_acc"));
  ns.count = FromTensor<int64_t>(Read(ar, "norm_count"));
  ns.mean = FromTensor<double>(Read(ar, "norm_mean"));
  ns.m2 = FromTensor<double>(Read(ar, "norm_m2"));
  return normalizer->Restore(ns);
}

// The number of our first demonstration episodes that the checkpoint's `saved` steps cover.
// The checkpoint's demonstrations must be ours or a prefix of ours (live demonstrations arrived
// after it was written): the first episodes covering exactly its steps.
StatusOr<int64_t> SavedDemoEpisodes(torch::serialize::InputArchive& ar, const DemoTensors& demos,
                                    int64_t saved, const std::string& dir) {
  const int64_t have = demos.steps();
  int64_t prefix_episodes = 0, prefix_steps = 0;
  while (prefix_steps < saved && prefix_episodes < static_cast<int64_t>(demos.lengths.size())) {
    prefix_steps += demos.lengths[prefix_episodes++];
  }
  torch::Tensor saved_episodes;
  const bool prefix = saved <= have && prefix_steps == saved &&
                      (!ar.try_read("demo_episodes", saved_episodes) ||
                       saved_episodes.item<int64_t>() == prefix_episodes);
  if (saved != have && !prefix) {
    return InvalidArgumentError(dir + ": checkpoint was made with other demonstrations (" +
                                std::to_string(saved) + " steps, now " + std::to_string(have) + ")");
  }
  return prefix_episodes;
}

// The BC sampler's state; over a prefix of our demonstrations (saved < have steps), the extra
// episodes join the restored samplers.
Status LoadBcState(torch::serialize::InputArchive& ar, TrainingState& s, int64_t saved,
                   int64_t have, int64_t prefix_episodes, const std::string& dir) {
  BcSampler::State bs;
  if (s.bc) {
    bs.cursor = FromTensor<int32_t>(Read(ar, "bc_cursor"));
    bs.hidden = FromTensor<float>(Read(ar, "bc_hidden"));
    bs.epochs = Read(ar, "bc_epochs").item<int64_t>();
  }
  if (saved < have) {
    if (s.bc && static_cast<int64_t>(bs.cursor.size()) != prefix_episodes) {
      return InvalidArgumentError(dir + ": BC state does not fit the demonstrations");
    }
    Status grown = s.GrowDemoSamplers(saved, s.bc ? &bs : nullptr);
    if (!grown.ok()) return Status(grown.code(), dir + ": " + grown.message());
  } else if (s.bc && !s.bc->Restore(bs)) {
    return InvalidArgumentError(dir + ": BC state does not fit the demonstrations");
  }
  return Status::Ok();
}

}  // namespace

Status Learner::Save(const std::string& dir) const {
  RETURN_IF_ERROR(MakeDirs(dir));
  const Impl& s = *impl_;
  try {
    SaveModule(s.policy, dir + "/policy.pt");
    SaveModule(s.critic, dir + "/critic.pt");
    if (s.discriminator) SaveModule(*s.discriminator, dir + "/discriminator.pt");
    torch::save(*s.policy_opt, dir + "/policy_opt.pt");
    if (s.critic_opt) torch::save(*s.critic_opt, dir + "/critic_opt.pt");
    if (s.discriminator_opt) torch::save(*s.discriminator_opt, dir + "/discriminator_opt.pt");
    torch::serialize::OutputArchive ar;
    const auto& ns = s.normalizer.state();
    ar.write("norm_acc", ToTensor(ns.accumulator, torch::kFloat64));
    ar.write("norm_count", ToTensor(ns.count, torch::kInt64));
    ar.write("norm_mean", ToTensor(ns.mean, torch::kFloat64));
    ar.write("norm_m2", ToTensor(ns.m2, torch::kFloat64));
    ar.write("demo_order", ToTensor(s.demo_order, torch::kInt64));
    ar.write("demo_ptr", Scalar(s.demo_ptr));
    ar.write("demo_episodes", Scalar(static_cast<int64_t>(s.demos.lengths.size())));
    ar.write("iteration", Scalar(s.iteration));
    ar.write("version", Scalar(s.version));
    if (s.bc) {
      const BcSampler::State bs = s.bc->state();
      ar.write("bc_cursor", ToTensor(bs.cursor, torch::kInt32));
      ar.write("bc_hidden", ToTensor(bs.hidden, torch::kFloat32));
      ar.write("bc_epochs", Scalar(bs.epochs));
    }
    ar.save_to(dir + "/state.pt");
  } catch (const c10::Error& e) {
    return InternalError(dir + ": cannot save learner state: " + e.what_without_backtrace());
  }
  return Status::Ok();
}

Status Learner::Load(const std::string& dir) {
  Impl& s = *impl_;
  try {
    LoadModels(s, dir);
    torch::serialize::InputArchive ar;
    ar.load_from(dir + "/state.pt");
    RETURN_IF_ERROR(LoadNormalizer(ar, &s.normalizer));
    std::vector<int64_t> order = FromTensor<int64_t>(Read(ar, "demo_order"));
    const int64_t have = s.demos.steps();
    const int64_t saved = static_cast<int64_t>(order.size());
    ASSIGN_OR_RETURN(const int64_t prefix_episodes, SavedDemoEpisodes(ar, s.demos, saved, dir));
    s.demo_order = order;
    s.demo_ptr = Read(ar, "demo_ptr").item<int64_t>();
    s.iteration = Read(ar, "iteration").item<int64_t>();
    s.version = Read(ar, "version").item<int64_t>();
    RETURN_IF_ERROR(LoadBcState(ar, s, saved, have, prefix_episodes, dir));
  } catch (const c10::Error& e) {
    return DataLossError(dir + ": cannot load learner state: " + e.what_without_backtrace());
  }
  return Status::Ok();
}

Status Learner::SavePolicy(const std::string& path) const {
  try {
    SaveModule(impl_->policy, path);
  } catch (const c10::Error& e) {
    return InternalError(path + ": cannot save policy: " + e.what_without_backtrace());
  }
  return Status::Ok();
}

}  // namespace mixture::learner
