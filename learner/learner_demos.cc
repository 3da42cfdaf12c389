// The Learner's demonstrations: as tensors, grown by live episodes (AddDemonstrations), and
// the greedy accuracy of the policy on them.
#include <algorithm>
#include <cstring>

#include "envs/comm_obs.h"
#include "envs/demos/demo_io.h"
#include "learner/learner_impl.h"

namespace mixture::learner {

DemoTensors MakeDemoTensors(const core::EnvSpec& spec, const std::vector<proto::DemoEpisode>& episodes,
                            int comm_size) {
  DemoTensors d;
  int64_t total = 0;
  for (const auto& e : episodes) total += e.length();
  const int n = spec.num_agents(), f = spec.team_obs_size(comm_size);
  d.obs = torch::empty({total, f});
  d.actions = torch::empty({total, n}, torch::kInt64);
  if (comm_size > 0) d.messages = torch::empty({total, n}, torch::kInt64);
  float* obs = d.obs.data_ptr<float>();
  int64_t* act = d.actions.data_ptr<int64_t>();
  int64_t row = 0;
  for (const auto& e : episodes) {
    d.lengths.push_back(e.length());
    for (int t = 0; t < e.length(); ++t, ++row) {
      if (comm_size > 0) {
        envs::BuildCommObservation(spec, e, t, obs + row * f);
        for (int i = 0; i < n; ++i) d.messages[row][i] = e.messages(t * n + i);
      } else {
        std::memcpy(obs + row * f, e.obs().data() + static_cast<size_t>(t) * f, sizeof(float) * f);
      }
      for (int i = 0; i < n; ++i) act[row * n + i] = e.actions(t * n + i);
    }
  }
  return d;
}

Status TrainingState::GrowDemoSamplers(int64_t old_steps, const BcSampler::State* old_bc) {
  const int64_t total = demos.steps();
  if (old_steps > total || static_cast<int64_t>(demo_order.size()) != old_steps) {
    return InternalError("demo_order does not fit the demonstrations");
  }
  for (int64_t i = old_steps; i < total; ++i) demo_order.push_back(i);
  // Uniform shuffle of the part the discriminator has not drawn yet, new steps included.
  const int64_t from = std::clamp<int64_t>(demo_ptr, 0, old_steps);
  rng.Shuffle(demo_order.data() + from, total - from);
  if (!bc) return Status::Ok();
  BcSampler::State st = old_bc != nullptr ? *old_bc : bc->state();
  const size_t trajectories = demos.lengths.size();
  if (st.cursor.size() > trajectories) return InvalidArgumentError("BC state has more trajectories than the demonstrations");
  int64_t old_segments = 0;  // segments of the trajectories the state covers
  for (size_t t = 0; t < st.cursor.size(); ++t) {
    old_segments += (demos.lengths[t] + config.segment_length - 1) / config.segment_length;
  }
  if (static_cast<int64_t>(st.hidden.size()) != old_segments * n * h) {
    return InvalidArgumentError("BC state does not fit the demonstrations");
  }
  auto grown = std::make_unique<BcSampler>(demos.lengths, config.segment_length, n * h,
                                           Rng::DeriveSeed(config.seed, 15));
  st.cursor.resize(trajectories, 0);  // the new trajectories: unstarted in the current epoch
  st.hidden.resize(static_cast<size_t>(grown->num_segments()) * grown->hidden_floats(), 0.0f);
  if (!grown->Restore(st)) return InternalError("cannot extend the BC sampler");
  bc = std::move(grown);
  return Status::Ok();
}

Status Learner::AddDemonstrations(const std::vector<proto::DemoEpisode>& episodes) {
  Impl& s = *impl_;
  if (episodes.empty()) return Status::Ok();
  if (s.demos.steps() == 0) return FailedPreconditionError("this learner has no demonstrations to add to");
  proto::DemoHeader header = envs::MakeDemoHeader(*s.spec, proto::DEMO_SOURCE_UNKNOWN, "", 0, s.k);
  header.set_max_steps(1 << 24);  // the episode cap is the demo source's business (it may differ, §4.5)
  for (size_t i = 0; i < episodes.size(); ++i) {
    Status st = envs::ValidateDemoEpisode(header, episodes[i]);
    if (!st.ok()) return Status(st.code(), "demonstration " + std::to_string(i) + ": " + st.message());
  }
  DemoTensors more = MakeDemoTensors(*s.spec, episodes, s.k);
  const int64_t old_steps = s.demos.steps();
  const BcSampler::State old_bc = s.bc ? s.bc->state() : BcSampler::State{};
  s.demos.obs = torch::cat({s.demos.obs, more.obs});
  s.demos.actions = torch::cat({s.demos.actions, more.actions});
  if (s.k > 0) s.demos.messages = torch::cat({s.demos.messages, more.messages});
  s.demos.lengths.insert(s.demos.lengths.end(), more.lengths.begin(), more.lengths.end());
  return s.GrowDemoSamplers(old_steps, s.bc ? &old_bc : nullptr);
}

int64_t Learner::demo_episodes() const { return static_cast<int64_t>(impl_->demos.lengths.size()); }
int64_t Learner::demo_steps() const { return impl_->demos.steps(); }

double Learner::DemoActionAccuracy() const {
  Impl& s = *impl_;
  if (s.demos.steps() == 0) return 0.0;
  torch::NoGradGuard no_grad;
  const core::TeamLayout& layout = s.policy.layout();
  constexpr int64_t kEpisodesPerBatch = 256;
  std::vector<int64_t> starts;
  int64_t first = 0;
  for (int len : s.demos.lengths) {
    starts.push_back(first);
    first += len;
  }
  const int64_t episodes = static_cast<int64_t>(starts.size());
  int64_t correct = 0, total = 0;
  for (int64_t e0 = 0; e0 < episodes; e0 += kEpisodesPerBatch) {
    const int64_t B = std::min(kEpisodesPerBatch, episodes - e0);
    int64_t L = 0;
    for (int64_t b = 0; b < B; ++b) L = std::max<int64_t>(L, s.demos.lengths[e0 + b]);
    std::vector<int64_t> idx(L * B);
    torch::Tensor mask = torch::zeros({L, B}, torch::kBool);
    for (int64_t b = 0; b < B; ++b) {
      const int64_t len = s.demos.lengths[e0 + b];
      for (int64_t t = 0; t < L; ++t) idx[t * B + b] = starts[e0 + b] + std::min(t, len - 1);
      mask.narrow(1, b, 1).narrow(0, 0, len).fill_(true);
    }
    const torch::Tensor rows = LongTensor(idx);
    const torch::Tensor obs = s.demos.obs.index_select(0, rows).view({L, B, s.f});
    const torch::Tensor act = s.demos.actions.index_select(0, rows).view({L, B, s.n});
    const model::PolicyOutput out = s.policy.Forward(obs, s.policy.InitialHidden(B));
    std::vector<torch::Tensor> greedy;
    for (int c = 0; c < layout.num_classes(); ++c) {
      greedy.push_back(out.logits[c].narrow(-1, s.k, layout.cls(c).num_actions).argmax(-1));
    }
    const torch::Tensor pred = greedy.size() == 1 ? greedy[0] : torch::cat(greedy, -1);  // [L, B, N]
    const torch::Tensor hit = pred.eq(act).logical_and(mask.unsqueeze(-1));
    correct += hit.sum().item<int64_t>();
    total += mask.sum().item<int64_t>() * s.n;
  }
  return total > 0 ? static_cast<double>(correct) / static_cast<double>(total) : 0.0;
}
}  // namespace mixture::learner
