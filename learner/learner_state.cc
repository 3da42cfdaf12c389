// Learner checkpoints: models and optimisers through LibTorch archives, the rest (normaliser,
// discriminator demo cursor, BC cursors and hidden states, counters) as tensors in state.pt.
// The files go through state_files.h: written from memory (a full disk is a Status naming the
// file), read whole and checked against the manifest's sizes and CRC-32s, every tensor read
// checked for its type and range before the training state takes it.
#include <torch/torch.h>

#include <filesystem>

#include "common/file_util.h"
#include "learner/learner.h"
#include "learner/learner_impl.h"
#include "learner/state_files.h"

namespace mixture::learner {
namespace {

using torch::serialize::InputArchive;
using torch::serialize::OutputArchive;

template <typename T>
torch::Tensor ToTensor(const std::vector<T>& v, torch::Dtype dtype) {
  return torch::tensor(std::vector<T>(v), dtype);
}

torch::Tensor Scalar(int64_t v) { return torch::tensor({v}, torch::kInt64); }

torch::Tensor Read(InputArchive& ar, const char* key) {
  torch::Tensor t;
  ar.read(key, t);
  return t;
}

template <typename T>
StatusOr<std::vector<T>> ReadValues(InputArchive& ar, const char* key, torch::Dtype dtype) {
  return TensorValues<T>(Read(ar, key), dtype, key);
}

Status LoadModule(torch::nn::Module& m, const std::string& dir, const char* name,
                  const std::vector<StateFile>* expected) {
  return ReadArchive(dir, name, expected, [&m](OutputArchive& ar) { m.save(ar); }, [&m](InputArchive& ar) {
    RETURN_IF_ERROR(CheckModuleArchive(m, ar));
    m.load(ar);
    return Status::Ok();
  });
}

Status LoadAdam(Adam& opt, const std::string& dir, const char* name, const std::vector<StateFile>* expected) {
  return ReadArchive(dir, name, expected, [&opt](OutputArchive& ar) { opt.Save(ar); },
                     [&opt](InputArchive& ar) { return opt.Load(ar); });
}

// The models and optimisers of `dir` (the optimisers' per-parameter states are replaced).
Status LoadModels(TrainingState& s, const std::string& dir,
                  const std::vector<StateFile>* expected) {
  RETURN_IF_ERROR(LoadModule(s.policy, dir, "policy.pt", expected));
  RETURN_IF_ERROR(LoadModule(s.critic, dir, "critic.pt", expected));
  if (s.discriminator) {
    RETURN_IF_ERROR(LoadModule(*s.discriminator, dir, "discriminator.pt", expected));
  }
  RETURN_IF_ERROR(LoadAdam(*s.policy_opt, dir, "policy_opt.pt", expected));
  if (s.critic_opt) RETURN_IF_ERROR(LoadAdam(*s.critic_opt, dir, "critic_opt.pt", expected));
  if (s.discriminator_opt) {
    RETURN_IF_ERROR(LoadAdam(*s.discriminator_opt, dir, "discriminator_opt.pt", expected));
  }
  s.adam_states_ready = false;
  return Status::Ok();
}

Status LoadNormalizer(InputArchive& ar, RewardNormalizer* normalizer) {
  RewardNormalizer::State ns;
  ASSIGN_OR_RETURN(ns.accumulator, ReadValues<double>(ar, "norm_acc", torch::kFloat64));
  ASSIGN_OR_RETURN(ns.count, ReadValues<int64_t>(ar, "norm_count", torch::kInt64));
  ASSIGN_OR_RETURN(ns.mean, ReadValues<double>(ar, "norm_mean", torch::kFloat64));
  ASSIGN_OR_RETURN(ns.m2, ReadValues<double>(ar, "norm_m2", torch::kFloat64));
  return normalizer->Restore(ns);
}

// The number of our first demonstration episodes that the checkpoint's `saved` steps cover.
// The checkpoint's demonstrations must be ours or a prefix of ours (live demonstrations arrived
// after it was written): the first episodes covering exactly its steps.
StatusOr<int64_t> SavedDemoEpisodes(InputArchive& ar, const DemoTensors& demos, int64_t saved) {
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
    return InvalidArgumentError("checkpoint was made with other demonstrations (" +
                                std::to_string(saved) + " steps, now " + std::to_string(have) + ")");
  }
  return prefix_episodes;
}

// The discriminator's sampling order over the checkpoint's `saved` expert steps and its cursor:
// every entry a step index, the cursor within the order (the update indexes through both).
Status LoadDemoOrder(InputArchive& ar, TrainingState& s, std::vector<int64_t> order) {
  const int64_t saved = static_cast<int64_t>(order.size());
  for (int64_t step : order) {
    if (step < 0 || step >= saved) {
      return DataLossError("demo_order holds a step outside [0, " + std::to_string(saved) + ")");
    }
  }
  ASSIGN_OR_RETURN(const int64_t ptr, ReadCount(ar, "demo_ptr"));
  if (ptr > saved) return DataLossError("demo_ptr is past the end of demo_order");
  s.demo_order = std::move(order);
  s.demo_ptr = ptr;
  return Status::Ok();
}

// The BC sampler's state; over a prefix of our demonstrations (saved < have steps), the extra
// episodes join the restored samplers.
Status LoadBcState(InputArchive& ar, TrainingState& s, int64_t saved, int64_t have,
                   int64_t prefix_episodes) {
  BcSampler::State bs;
  if (s.bc) {
    ASSIGN_OR_RETURN(bs.cursor, ReadValues<int32_t>(ar, "bc_cursor", torch::kInt32));
    ASSIGN_OR_RETURN(bs.hidden, ReadValues<float>(ar, "bc_hidden", torch::kFloat32));
    ASSIGN_OR_RETURN(bs.epochs, ReadCount(ar, "bc_epochs"));
  }
  if (saved < have) {
    if (s.bc && static_cast<int64_t>(bs.cursor.size()) != prefix_episodes) {
      return InvalidArgumentError("BC state does not fit the demonstrations");
    }
    return s.GrowDemoSamplers(saved, s.bc ? &bs : nullptr);
  }
  if (s.bc && !s.bc->Restore(bs)) {
    return InvalidArgumentError("BC state does not fit the demonstrations");
  }
  return Status::Ok();
}

Status LoadState(InputArchive& ar, TrainingState& s) {
  RETURN_IF_ERROR(LoadNormalizer(ar, &s.normalizer));
  ASSIGN_OR_RETURN(std::vector<int64_t> order,
                   ReadValues<int64_t>(ar, "demo_order", torch::kInt64));
  const int64_t have = s.demos.steps();
  const int64_t saved = static_cast<int64_t>(order.size());
  ASSIGN_OR_RETURN(const int64_t prefix_episodes, SavedDemoEpisodes(ar, s.demos, saved));
  RETURN_IF_ERROR(LoadDemoOrder(ar, s, std::move(order)));
  ASSIGN_OR_RETURN(s.iteration, ReadCount(ar, "iteration"));
  ASSIGN_OR_RETURN(s.version, ReadCount(ar, "version"));
  return LoadBcState(ar, s, saved, have, prefix_episodes);
}

void WriteState(const TrainingState& s, OutputArchive& ar) {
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
}

Status SaveModule(const torch::nn::Module& m, const std::string& dir, const char* name,
                  std::vector<StateFile>* files) {
  return WriteArchive(dir, name, [&m](OutputArchive& ar) { m.save(ar); }, files);
}

Status SaveAdam(const Adam& opt, const std::string& dir, const char* name,
                std::vector<StateFile>* files) {
  return WriteArchive(dir, name, [&opt](OutputArchive& ar) { opt.Save(ar); }, files);
}

}  // namespace

Status Learner::Save(const std::string& dir, std::vector<StateFile>* files) const {
  RETURN_IF_ERROR(MakeDirs(dir));
  const Impl& s = *impl_;
  std::vector<StateFile> written;
  RETURN_IF_ERROR(SaveModule(s.policy, dir, "policy.pt", &written));
  RETURN_IF_ERROR(SaveModule(s.critic, dir, "critic.pt", &written));
  if (s.discriminator) {
    RETURN_IF_ERROR(SaveModule(*s.discriminator, dir, "discriminator.pt", &written));
  }
  RETURN_IF_ERROR(SaveAdam(*s.policy_opt, dir, "policy_opt.pt", &written));
  if (s.critic_opt) RETURN_IF_ERROR(SaveAdam(*s.critic_opt, dir, "critic_opt.pt", &written));
  if (s.discriminator_opt) {
    RETURN_IF_ERROR(SaveAdam(*s.discriminator_opt, dir, "discriminator_opt.pt", &written));
  }
  RETURN_IF_ERROR(
      WriteArchive(dir, "state.pt", [&s](OutputArchive& ar) { WriteState(s, ar); }, &written));
  if (files != nullptr) *files = std::move(written);
  return Status::Ok();
}

Status Learner::Load(const std::string& dir, const std::vector<StateFile>* expected) {
  Impl& s = *impl_;
  RETURN_IF_ERROR(LoadModels(s, dir, expected));
  return ReadArchive(dir, "state.pt", expected, [&s](OutputArchive& ar) { WriteState(s, ar); },
                     [&s](InputArchive& ar) { return LoadState(ar, s); });
}

Status Learner::SavePolicy(const std::string& path) const {
  const std::filesystem::path p(path);
  const std::string dir = p.has_parent_path() ? p.parent_path().string() : ".";
  return SaveModule(impl_->policy, dir, p.filename().c_str(), nullptr);
}

}  // namespace mixture::learner
