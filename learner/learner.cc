#include "learner/learner.h"

#include <algorithm>
#include <cmath>
#include <chrono>
#include <cstring>
#include <numeric>

#include "common/logging.h"
#include "envs/kmeans.h"
#include "learner/adam_step.h"
#include "learner/learner_impl.h"
#include "learner/losses.h"

namespace mixture::learner {
namespace {

torch::Tensor Long(const std::vector<int64_t>& v) {
  return torch::tensor(v, torch::kInt64);
}

DemoTensors MakeDemoTensors(const envs::EnvSpec& spec, const std::vector<proto::DemoEpisode>& episodes,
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

torch::Tensor Rows(const torch::Tensor& t, const torch::Tensor& idx) {
  return t.defined() ? t.index_select(0, idx) : torch::Tensor();
}

}  // namespace

Learner::Impl::Impl(const TrainerConfig& c, std::shared_ptr<const envs::EnvSpec> s)
    : config(c),
      spec(std::move(s)),
      n(spec->num_agents()),
      f(spec->team_obs_size(c.model.comm_size)),
      h(c.model.hidden),
      k(c.model.comm_size),
      policy(*spec, c.model, Rng::DeriveSeed(c.seed, 11)),
      critic(*spec, c.model, Rng::DeriveSeed(c.seed, 12)),
      normalizer(spec->num_agents(), c.gamma, c.q6_first_std_is_mean),
      rng(Rng::DeriveSeed(c.seed, 13)) {}

Learner::Learner(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Learner::~Learner() = default;

StatusOr<std::unique_ptr<Learner>> Learner::Create(const TrainerConfig& config,
                                                   std::shared_ptr<const envs::EnvSpec> spec,
                                                   const envs::Demonstrations* demos) {
  RETURN_IF_ERROR(ValidateTrainerConfig(config));
  const bool needs_demos = config.model.discriminator != DiscriminatorKind::kNone ||
                           config.method == Method::kBcDc || (config.combined && config.bc_weight > 0);
  if (needs_demos && (demos == nullptr || demos->episodes.empty())) {
    return FailedPreconditionError(std::string("method ") + MethodName(config.method) +
                                   " needs demonstrations");
  }
  if (demos && config.model.comm_size > 0 && !demos->header.with_comm()) {
    return InvalidArgumentError("method " + std::string(MethodName(config.method)) +
                                " needs demonstrations with messages (demos generate --with-comm)");
  }
  torch::manual_seed(Rng::DeriveSeed(config.seed, 10));
  auto impl = std::make_unique<Impl>(config, spec);
  Impl& s = *impl;
  if (config.model.discriminator != DiscriminatorKind::kNone) {
    s.discriminator = std::make_shared<Discriminator>(*spec, config.model, Rng::DeriveSeed(config.seed, 14));
    s.discriminator_opt = std::make_unique<torch::optim::Adam>(
        s.discriminator->parameters(), torch::optim::AdamOptions(config.discriminator_lr));
  }
  // Parameter groups (§5.8): by default everything that should learn is optimised; Q2 leaves
  // the attention and reverse models out under the PPO / BC trainers.
  std::vector<torch::Tensor> policy_params = s.policy.core_parameters();
  const bool drop_comm = config.q2_untrained_comm_modules && !config.combined;
  if (!drop_comm) {
    for (const auto& p : s.policy.comm_parameters()) policy_params.push_back(p);
    for (const auto& p : s.policy.reverse_parameters()) policy_params.push_back(p);
  }
  std::vector<torch::Tensor> critic_params = s.critic.parameters();
  if (config.combined) {
    std::vector<torch::Tensor> all = policy_params;
    all.insert(all.end(), critic_params.begin(), critic_params.end());
    s.policy_opt = std::make_unique<torch::optim::Adam>(all, torch::optim::AdamOptions(config.lr));
    s.clipped = all;
  } else {
    s.policy_opt = std::make_unique<torch::optim::Adam>(policy_params,
                                                        torch::optim::AdamOptions(config.lr));
    if (config.critic_lr > 0) {
      s.critic_opt = std::make_unique<torch::optim::Adam>(critic_params,
                                                          torch::optim::AdamOptions(config.critic_lr));
    }
    // The clip covers every agent-group parameter (§7.1), trained or not (Q2).
    s.clipped = s.policy.parameters();
    s.clipped.insert(s.clipped.end(), critic_params.begin(), critic_params.end());
  }
  if (FusedPpo::Supports(config)) {
    s.fused = std::make_unique<FusedPpo>(s.policy, s.critic, config);
    int64_t clipped_elements = 0;  // the split step's norm is over the tracked parameters
    for (const auto& p : s.clipped) clipped_elements += p.numel();
    MIXTURE_CHECK(clipped_elements == s.fused->tracked_elements());
  }
  if (s.discriminator && config.fused_update) {
    s.fused_discriminator = std::make_unique<FusedDiscriminator>(*s.discriminator);
  }
  if (demos != nullptr && !demos->episodes.empty()) {
    s.demos = MakeDemoTensors(*spec, demos->episodes, config.model.comm_size);
    s.demo_order.resize(s.demos.steps());
    std::iota(s.demo_order.begin(), s.demo_order.end(), 0);
    for (int64_t i = s.demos.steps() - 1; i > 0; --i) {
      std::swap(s.demo_order[i], s.demo_order[s.rng.UniformInt(static_cast<uint32_t>(i + 1))]);
    }
    s.bc = std::make_unique<BcSampler>(s.demos.lengths, config.segment_length, s.n * s.h,
                                       Rng::DeriveSeed(config.seed, 15));
    const bool bc_active = config.method == Method::kBcDc || (config.combined && config.bc_weight > 0);
    const int batch = config.method == Method::kBcDc ? config.bc_offline_minibatch : config.bc_minibatch;
    if (bc_active && s.bc->num_trajectories() <= batch) {
      return FailedPreconditionError("behavioural cloning needs more than " + std::to_string(batch) +
                                     " demonstration episodes, got " +
                                     std::to_string(s.bc->num_trajectories()) + " (raise demo_steps)");
    }
    if (s.discriminator && s.demos.steps() < config.discriminator_minibatch) {
      return FailedPreconditionError("the discriminator needs at least " +
                                     std::to_string(config.discriminator_minibatch) +
                                     " demonstration steps, got " + std::to_string(s.demos.steps()));
    }
  }
  return std::unique_ptr<Learner>(new Learner(std::move(impl)));
}

Status Learner::Impl::GrowDemoSamplers(int64_t old_steps, const BcSampler::State* old_bc) {
  const int64_t total = demos.steps();
  if (old_steps > total || static_cast<int64_t>(demo_order.size()) != old_steps) {
    return InternalError("demo_order does not fit the demonstrations");
  }
  for (int64_t i = old_steps; i < total; ++i) demo_order.push_back(i);
  // Uniform shuffle of the part the discriminator has not drawn yet, new steps included.
  const int64_t from = std::clamp<int64_t>(demo_ptr, 0, old_steps);
  for (int64_t i = total - 1; i > from; --i) {
    const int64_t j = from + rng.UniformInt(static_cast<uint32_t>(i - from + 1));
    std::swap(demo_order[i], demo_order[j]);
  }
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

void Learner::Impl::ReseedForIteration() {
  const uint64_t base = Rng::DeriveSeed(config.seed, 1000 + static_cast<uint64_t>(iteration));
  rng.Seed(Rng::DeriveSeed(base, 0));
  policy.Seed(Rng::DeriveSeed(base, 1));
  critic.Seed(Rng::DeriveSeed(base, 2));
  if (discriminator) discriminator->Seed(Rng::DeriveSeed(base, 3));
  if (bc) bc->Reseed(Rng::DeriveSeed(base, 4));
}

PackedRollout Learner::Impl::Pack(const std::vector<TrajectoryChunk>& chunks) const {
  PackedRollout r;
  r.E = static_cast<int64_t>(chunks.size());
  for (const auto& c : chunks) r.T = std::max<int64_t>(r.T, c.length);
  const int64_t T = r.T, E = r.E;
  r.obs = torch::zeros({T, E, f});
  r.actions = torch::zeros({T, E, n}, torch::kInt64);
  if (k > 0) r.messages = torch::zeros({T, E, n}, torch::kInt64);
  r.old_log_probs = torch::zeros({T, E, n});
  r.env_rewards = torch::zeros({T, E, n});
  r.terminals = torch::ones({T, E}, torch::kUInt8);
  r.mask = torch::zeros({T, E});
  float* obs = r.obs.data_ptr<float>();
  int64_t* act = r.actions.data_ptr<int64_t>();
  int64_t* msg = k > 0 ? r.messages.data_ptr<int64_t>() : nullptr;
  float* lp = r.old_log_probs.data_ptr<float>();
  float* rew = r.env_rewards.data_ptr<float>();
  uint8_t* term = r.terminals.data_ptr<uint8_t>();
  float* mask = r.mask.data_ptr<float>();
  int64_t segments = 0;
  for (const auto& c : chunks) segments += static_cast<int64_t>(c.segment_starts.size());
  r.segment_hidden = torch::empty({segments, n, h});
  float* hid = r.segment_hidden.data_ptr<float>();
  for (int64_t e = 0; e < E; ++e) {
    const TrajectoryChunk& c = chunks[e];
    for (int64_t t = 0; t < c.length; ++t) {
      const int64_t row = t * E + e;
      std::memcpy(obs + row * f, c.obs.data() + t * f, sizeof(float) * f);
      for (int i = 0; i < n; ++i) {
        act[row * n + i] = c.actions[t * n + i];
        if (msg) msg[row * n + i] = c.messages[t * n + i];
        lp[row * n + i] = c.log_probs[t * n + i];
        rew[row * n + i] = c.env_rewards[t * n + i];
      }
      term[row] = c.terminals[t];
      mask[row] = 1.0f;
    }
    for (size_t s = 0; s < c.segment_starts.size(); ++s) {
      const int64_t start = c.segment_starts[s];
      const int64_t end = s + 1 < c.segment_starts.size() ? c.segment_starts[s + 1] : c.length;
      r.seg_env.push_back(e);
      r.seg_start.push_back(start);
      r.seg_length.push_back(end - start);
    }
    std::memcpy(hid, c.segment_hidden.data(), sizeof(float) * c.segment_hidden.size());
    hid += c.segment_hidden.size();
  }
  return r;
}

// GAIL rewards log D (or the env reward), normalised per agent over the valid steps in
// env-major order (env 0's stream, then env 1's, ...; one env = the reference's order).
torch::Tensor Learner::Impl::TrainingRewards(const PackedRollout& r) {
  torch::NoGradGuard no_grad;
  torch::Tensor raw;
  if (fused_discriminator) {
    raw = torch::empty({r.T, r.E, n});
    FusedDiscriminator::Steps steps;
    steps.count = r.T * r.E;
    steps.obs = r.obs.data_ptr<float>();
    steps.actions = r.actions.data_ptr<int64_t>();
    steps.messages = k > 0 ? r.messages.data_ptr<int64_t>() : nullptr;
    const RunOnThreadsFn on_threads = [this](const std::function<void(int, int)>& fn) { fused->RunOnThreads(fn); };
    fused_discriminator->Rewards(steps, raw.data_ptr<float>(), fused && fused->threads() > 1 ? &on_threads : nullptr);
  } else {
    raw = discriminator ? discriminator->Rewards(r.obs, r.actions, r.messages) : r.env_rewards.clone();
  }
  raw = raw.contiguous();
  torch::Tensor out = torch::zeros_like(raw);
  const float* mask = r.mask.data_ptr<float>();
  std::vector<float> stream;
  std::vector<int64_t> rows;
  for (int64_t e = 0; e < r.E; ++e) {
    for (int64_t t = 0; t < r.T && mask[t * r.E + e] > 0; ++t) rows.push_back(t * r.E + e);
  }
  stream.resize(rows.size() * n);
  const float* src = raw.data_ptr<float>();
  for (size_t j = 0; j < rows.size(); ++j) std::memcpy(&stream[j * n], src + rows[j] * n, sizeof(float) * n);
  normalizer.Normalize(stream.data(), static_cast<int64_t>(rows.size()));
  float* dst = out.data_ptr<float>();
  for (size_t j = 0; j < rows.size(); ++j) std::memcpy(dst + rows[j] * n, &stream[j * n], sizeof(float) * n);
  return out;
}

void Learner::Impl::UpdateDiscriminator(const PackedRollout& r, IterationMetrics* m) {
  if (!discriminator) return;
  const torch::Tensor valid = r.mask.reshape({-1}).nonzero().squeeze(1).contiguous();
  const int64_t* valid_rows = valid.data_ptr<int64_t>();
  const int64_t steps = valid.size(0), mb = config.discriminator_minibatch;
  std::vector<int64_t> perm(steps);
  std::iota(perm.begin(), perm.end(), 0);
  for (int64_t i = steps - 1; i > 0; --i) std::swap(perm[i], perm[rng.UniformInt(static_cast<uint32_t>(i + 1))]);
  // The LibTorch path gathers the valid steps; the fused one reads them in place.
  torch::Tensor obs, act, msg;
  if (!fused_discriminator) {
    obs = r.obs.reshape({-1, f}).index_select(0, valid);
    act = r.actions.reshape({-1, n}).index_select(0, valid);
    if (k > 0) msg = r.messages.reshape({-1, n}).index_select(0, valid);
  }
  std::vector<int64_t> policy_rows(mb);
  const int64_t demo_steps = demos.steps();
  const bool split = fused && fused->threads() > 1;
  const RunOnThreadsFn on_threads = [this](const std::function<void(int, int)>& fn) { fused->RunOnThreads(fn); };
  int updates = 0;
  for (int64_t b = 0; b + mb <= steps && mb <= demo_steps; b += mb) {
    if (demo_ptr + mb > demo_steps) {
      demo_ptr = 0;
      for (int64_t i = demo_steps - 1; i > 0; --i) {
        std::swap(demo_order[i], demo_order[rng.UniformInt(static_cast<uint32_t>(i + 1))]);
      }
    }
    if (fused_discriminator) {
      for (int64_t j = 0; j < mb; ++j) policy_rows[j] = valid_rows[perm[b + j]];
      FusedDiscriminator::Steps pol, exp;
      pol.count = exp.count = mb;
      pol.rows = policy_rows.data();
      pol.obs = r.obs.data_ptr<float>();
      pol.actions = r.actions.data_ptr<int64_t>();
      pol.messages = k > 0 ? r.messages.data_ptr<int64_t>() : nullptr;
      exp.rows = demo_order.data() + demo_ptr;
      exp.obs = demos.obs.data_ptr<float>();
      exp.actions = demos.actions.data_ptr<int64_t>();
      exp.messages = k > 0 ? demos.messages.data_ptr<int64_t>() : nullptr;
      demo_ptr += mb;
      // With update threads: the two batches on two threads, the step split by parameters.
      const FusedDiscriminator::Stats st = fused_discriminator->Gradients(pol, exp, split ? &on_threads : nullptr);
      if (split) {
        AdamEnsureState(*discriminator_opt);  // a dozen parameters
        fused->RunOnThreads([this](int part, int parts) { AdamStep(*discriminator_opt, part, parts); });
      } else {
        AdamStep(*discriminator_opt);
      }
      m->discriminator_loss += st.loss;
      m->policy_prob += st.policy_prob;
      m->expert_prob += st.expert_prob;
      ++updates;
      continue;
    }
    const torch::Tensor rb = Long(std::vector<int64_t>(perm.begin() + b, perm.begin() + b + mb));
    const torch::Tensor db =
        Long(std::vector<int64_t>(demo_order.begin() + demo_ptr, demo_order.begin() + demo_ptr + mb));
    demo_ptr += mb;
    const torch::Tensor pol = discriminator->Logits(Rows(obs, rb), Rows(act, rb), Rows(msg, rb));
    const torch::Tensor exp = discriminator->Logits(Rows(demos.obs, db), Rows(demos.actions, db),
                                                    Rows(demos.messages, db));
    const torch::Tensor loss = DiscriminatorLoss(pol, exp);
    discriminator_opt->zero_grad();
    loss.backward();
    discriminator_opt->step();
    m->discriminator_loss += loss.item<double>();
    m->policy_prob += torch::sigmoid(pol).mean().item<double>();
    m->expert_prob += torch::sigmoid(exp).mean().item<double>();
    ++updates;
  }
  if (updates > 0) {
    m->discriminator_loss /= updates;
    m->policy_prob /= updates;
    m->expert_prob /= updates;
  }
}

void Learner::Impl::ZeroGrad() {
  // Also the modules outside the optimisers (Q2), whose gradients enter the clip norm.
  policy.zero_grad();
  critic.zero_grad();
}

void Learner::Impl::Step() {
  if (fused) {  // the same clip and Adam step as plain loops (learner/adam_step.h)
    if (fused->threads() == 1) {
      if (config.grad_clip > 0) ClipGradNorm(clipped, config.grad_clip);
      AdamStep(*policy_opt);
      if (critic_opt) AdamStep(*critic_opt);
      return;
    }
    // Split by parameters over the update's threads: the helpers' gradients summed into the
    // .grad buffers together with the norm's partial sums (the tracked parameters are exactly
    // the clipped ones), then each thread steps its share with the clip coefficient applied as
    // it reads the gradients.
    const double sum = fused->SumGradients();
    float scale = 1.0f;
    if (config.grad_clip > 0) {
      const double coef = config.grad_clip / (std::sqrt(sum) + 1e-6);
      if (coef < 1.0) scale = static_cast<float>(coef);
    }
    if (!adam_states_ready) {
      AdamEnsureState(*policy_opt);
      if (critic_opt) AdamEnsureState(*critic_opt);
    }
    adam_states_ready = true;
    fused->RunOnThreads([this, scale](int part, int parts) {
      AdamStep(*policy_opt, part, parts, scale);
      if (critic_opt) AdamStep(*critic_opt, part, parts, scale);
    });
    return;
  }
  if (config.grad_clip > 0) torch::nn::utils::clip_grad_norm_(clipped, config.grad_clip);
  policy_opt->step();
  if (critic_opt) critic_opt->step();
}

torch::Tensor Learner::Impl::BcLoss(int batch, std::vector<BcSegment>* segs,
                                    torch::Tensor* final_hidden) {
  *segs = bc->Next(batch);
  if (segs->empty()) return torch::zeros({});
  const int64_t B = static_cast<int64_t>(segs->size());
  int64_t L = 0;
  for (const auto& s : *segs) L = std::max<int64_t>(L, s.length);
  std::vector<int64_t> idx(L * B);
  torch::Tensor mask = torch::zeros({L, B});
  torch::Tensor h0 = torch::empty({B, n, h});
  for (int64_t b = 0; b < B; ++b) {
    const BcSegment& s = (*segs)[b];
    for (int64_t t = 0; t < L; ++t) idx[t * B + b] = s.first_step + std::min<int64_t>(t, s.length - 1);
    mask.narrow(1, b, 1).narrow(0, 0, s.length).fill_(1.0f);
    std::memcpy(h0[b].data_ptr<float>(), bc->hidden(s.segment), sizeof(float) * n * h);
  }
  const torch::Tensor rows = Long(idx);
  const torch::Tensor obs = demos.obs.index_select(0, rows).view({L, B, f});
  const torch::Tensor act = demos.actions.index_select(0, rows).view({L, B, n});
  const torch::Tensor msg = k > 0 ? demos.messages.index_select(0, rows).view({L, B, n}) : torch::Tensor();
  PolicyOutput out = policy.Forward(obs, h0);
  *final_hidden = out.hidden.detach();
  return learner::BcLoss(policy.LogProb(out.logits, act, msg), mask);
}

void Learner::Impl::CarryBcHidden(const std::vector<BcSegment>& segs,
                                  const torch::Tensor& final_hidden) {
  const torch::Tensor hid = final_hidden.contiguous();
  for (size_t b = 0; b < segs.size(); ++b) {
    if (segs[b].next_segment < 0) continue;
    const int64_t row = static_cast<int64_t>(b) % hid.size(0);
    std::memcpy(bc->hidden(segs[b].next_segment), hid[row].data_ptr<float>(), sizeof(float) * n * h);
  }
}

// Rows (into the flattened [T * E] rollout) of a minibatch of segments, padded to the longest
// segment by repeating its last step; mask marks the real steps.
SegmentBatch GatherSegments(const PackedRollout& r, const int64_t* segments, int64_t batch) {
  SegmentBatch mb;
  mb.B = batch;
  for (int64_t b = 0; b < batch; ++b) mb.L = std::max(mb.L, r.seg_length[segments[b]]);
  std::vector<int64_t> idx(mb.L * batch);
  mb.mask = torch::zeros({mb.L, batch});
  for (int64_t b = 0; b < batch; ++b) {
    const int64_t s = segments[b];
    for (int64_t t = 0; t < mb.L; ++t) {
      idx[t * batch + b] = (r.seg_start[s] + std::min(t, r.seg_length[s] - 1)) * r.E + r.seg_env[s];
    }
    mb.mask.narrow(1, b, 1).narrow(0, 0, r.seg_length[s]).fill_(1.0f);
  }
  mb.rows = Long(idx);
  mb.segments = Long(std::vector<int64_t>(segments, segments + batch));
  return mb;
}

void Learner::Impl::PpoUpdate(const PackedRollout& r, const SegmentBatch& mb,
                              const torch::Tensor& flat_adv, const torch::Tensor& flat_tgt,
                              IterationMetrics* m) {
  const int64_t L = mb.L, B = mb.B;
  using Clock = std::chrono::steady_clock;
  auto lap = [](Clock::time_point& t) {
    const Clock::time_point now = Clock::now();
    const double s = std::chrono::duration<double>(now - t).count();
    t = now;
    return s;
  };
  Clock::time_point t = Clock::now();
  auto take = [&](const torch::Tensor& flat, int64_t width) {
    return flat.defined() ? flat.reshape({-1, width}).index_select(0, mb.rows).view({L, B, width})
                          : torch::Tensor();
  };
  const torch::Tensor obs = take(r.obs, f), act = take(r.actions, n), msg = take(r.messages, n);
  PolicyOutput out = policy.Forward(obs, r.segment_hidden.index_select(0, mb.segments));
  const torch::Tensor lp = policy.LogProb(out.logits, act, msg);
  const torch::Tensor pl = PpoPolicyLoss(lp, take(r.old_log_probs, n), take(flat_adv, n), mb.mask,
                                         config.clip);
  const torch::Tensor vl = ValueLoss(critic.Forward(obs, act, msg), take(flat_tgt, n), mb.mask);
  const torch::Tensor mim = policy.MimLoss(out, mb.mask);
  torch::Tensor loss = pl + config.value_coef * vl + mim;
  std::vector<BcSegment> bc_segs;
  torch::Tensor bc_final;
  if (config.combined && config.bc_weight > 0 && bc) {
    const torch::Tensor bl = BcLoss(config.bc_minibatch, &bc_segs, &bc_final);
    loss = loss + config.bc_weight * bl;
    m->bc_loss += bl.item<double>();
  }
  m->ppo_forward_seconds += lap(t);
  ZeroGrad();
  loss.backward();
  m->ppo_backward_seconds += lap(t);
  Step();
  m->ppo_step_seconds += lap(t);
  if (!bc_segs.empty()) {
    CarryBcHidden(bc_segs, config.q3_bc_hidden_from_ppo ? out.hidden.detach() : bc_final);
  }
  m->policy_loss += pl.item<double>();
  m->value_loss += vl.item<double>();
  m->mim_loss += mim.item<double>();
  ++m->updates;
}

// The fused pass reads the minibatch in place from the packed rollout (rows of [T * E]).
void Learner::Impl::FusedUpdate(const PackedRollout& r, const int64_t* segments, int64_t batch,
                                const torch::Tensor& flat_adv, const torch::Tensor& flat_tgt,
                                IterationMetrics* m) {
  using Clock = std::chrono::steady_clock;
  const Clock::time_point t0 = Clock::now();
  int64_t L = 0;
  for (int64_t b = 0; b < batch; ++b) L = std::max(L, r.seg_length[segments[b]]);
  fused_rows.resize(L * batch);
  fused_lengths.resize(batch);
  for (int64_t b = 0; b < batch; ++b) {
    const int64_t s = segments[b];
    fused_lengths[b] = r.seg_length[s];
    for (int64_t t = 0; t < L; ++t) {
      fused_rows[t * batch + b] = (r.seg_start[s] + std::min(t, r.seg_length[s] - 1)) * r.E + r.seg_env[s];
    }
  }
  MIXTURE_CHECK(flat_adv.is_contiguous() && flat_tgt.is_contiguous());
  FusedBatch fb;
  fb.L = L;
  fb.B = batch;
  fb.obs = r.obs.data_ptr<float>();
  fb.actions = r.actions.data_ptr<int64_t>();
  fb.messages = r.messages.defined() ? r.messages.data_ptr<int64_t>() : nullptr;
  fb.old_log_probs = r.old_log_probs.data_ptr<float>();
  fb.advantages = flat_adv.data_ptr<float>();
  fb.targets = flat_tgt.data_ptr<float>();
  fb.h0 = r.segment_hidden.data_ptr<float>();
  fb.rows = fused_rows.data();
  fb.h0_rows = segments;
  fb.lengths = fused_lengths.data();
  const FusedLosses fl = fused->Run(fb);
  Clock::time_point t1 = Clock::now();
  m->ppo_forward_seconds += std::chrono::duration<double>(t1 - t0).count() - fl.backward_seconds;
  m->ppo_backward_seconds += fl.backward_seconds;
  // The combined trainer's BC term (medium / hard): a second fused pass over demonstration
  // segments whose gradient accumulates onto the PPO one.
  std::vector<BcSegment> bc_segs;
  if (config.combined && config.bc_weight > 0 && bc) bc_segs = bc->Next(config.bc_minibatch);
  if (!bc_segs.empty()) {
    const int64_t nb = static_cast<int64_t>(bc_segs.size());
    int64_t bl_max = 0;
    for (const auto& sg : bc_segs) bl_max = std::max<int64_t>(bl_max, sg.length);
    fused_bc_rows.resize(bl_max * nb);
    fused_bc_lengths.resize(nb);
    fused_bc_h0.resize(static_cast<size_t>(nb) * n * h);
    fused_bc_final.resize(fused_bc_h0.size());
    for (int64_t b = 0; b < nb; ++b) {
      const BcSegment& sg = bc_segs[b];
      fused_bc_lengths[b] = sg.length;
      for (int64_t t = 0; t < bl_max; ++t) fused_bc_rows[t * nb + b] = sg.first_step + std::min<int64_t>(t, sg.length - 1);
      std::memcpy(&fused_bc_h0[static_cast<size_t>(b) * n * h], bc->hidden(sg.segment), sizeof(float) * n * h);
    }
    FusedBatch demo;
    demo.L = bl_max;
    demo.B = nb;
    demo.obs = demos.obs.data_ptr<float>();
    demo.actions = demos.actions.data_ptr<int64_t>();
    demo.messages = k > 0 ? demos.messages.data_ptr<int64_t>() : nullptr;
    demo.rows = fused_bc_rows.data();
    demo.lengths = fused_bc_lengths.data();
    demo.h0 = fused_bc_h0.data();
    const FusedLosses bl = fused->RunBc(demo, config.bc_weight, fused_bc_final.data());
    m->bc_loss += bl.policy;
    const Clock::time_point t2 = Clock::now();
    m->ppo_forward_seconds += std::chrono::duration<double>(t2 - t1).count() - bl.backward_seconds;
    m->ppo_backward_seconds += bl.backward_seconds;
    t1 = t2;
  }
  Step();
  m->ppo_step_seconds += std::chrono::duration<double>(Clock::now() - t1).count();
  for (size_t b = 0; b < bc_segs.size(); ++b) {  // the BC hidden-state carry (§7.3)
    if (bc_segs[b].next_segment < 0) continue;
    std::memcpy(bc->hidden(bc_segs[b].next_segment), &fused_bc_final[b * n * h], sizeof(float) * n * h);
  }
  m->policy_loss += fl.policy;
  m->value_loss += fl.value;
  m->mim_loss += fl.mim;
  ++m->updates;
}

// Each epoch: values and GAE with the current critic, a fresh shuffle of the segments, then one
// update per full minibatch (the remainder is dropped, §7.1).
void Learner::Impl::PpoEpochs(const PackedRollout& r, const torch::Tensor& rewards,
                              IterationMetrics* m) {
  const int64_t S = static_cast<int64_t>(r.seg_env.size()), B = config.minibatch_segments;
  std::vector<int64_t> order(S);
  std::iota(order.begin(), order.end(), 0);
  for (int epoch = 0; epoch < config.epochs; ++epoch) {
    torch::Tensor adv, targets;
    {
      torch::NoGradGuard no_grad;
      torch::Tensor values;
      if (config.fused_update) {
        values = torch::empty({r.T, r.E, n});
        const int64_t* messages = k > 0 ? r.messages.data_ptr<int64_t>() : nullptr;
        if (fused) {  // spread over the update threads
          fused->Values(r.T * r.E, r.obs.data_ptr<float>(), r.actions.data_ptr<int64_t>(), messages,
                        values.data_ptr<float>());
        } else {
          FusedCriticValues(critic, r.T * r.E, r.obs.data_ptr<float>(), r.actions.data_ptr<int64_t>(), messages,
                            values.data_ptr<float>());
        }
      } else {
        values = critic.Forward(r.obs, r.actions, r.messages);
      }
      std::tie(adv, targets) =
          ComputeGae(rewards, values, r.terminals, config.gamma, config.gae_lambda);
    }
    for (int64_t i = S - 1; i > 0; --i) {
      std::swap(order[i], order[rng.UniformInt(static_cast<uint32_t>(i + 1))]);
    }
    for (int64_t g = 0; g + B <= S; g += B) {
      if (fused) {
        FusedUpdate(r, order.data() + g, B, adv, targets, m);
      } else {
        PpoUpdate(r, GatherSegments(r, order.data() + g, B), adv, targets, m);
      }
    }
  }
  if (m->updates > 0) {
    m->policy_loss /= m->updates;
    m->value_loss /= m->updates;
    m->mim_loss /= m->updates;
    m->bc_loss /= m->updates;
  }
}

IterationMetrics Learner::RunIteration(const std::vector<TrajectoryChunk>& chunks) {
  const auto start = std::chrono::steady_clock::now();
  Impl& s = *impl_;
  s.ReseedForIteration();
  IterationMetrics m;
  m.iteration = s.iteration + 1;
  double length_sum = 0, won = 0;
  for (const auto& c : chunks) {
    m.env_steps += c.length;
    for (size_t j = 0; j < c.episode_lengths.size(); ++j) {
      ++m.episodes;
      length_sum += c.episode_lengths[j];
      won += c.episode_won[j];
    }
  }
  if (m.episodes > 0) {
    m.rollout_length = length_sum / m.episodes;
    m.rollout_won = won / m.episodes;
  }
  auto since = [](std::chrono::steady_clock::time_point t) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
  };
  auto t = std::chrono::steady_clock::now();
  const PackedRollout r = s.Pack(chunks);
  const torch::Tensor rewards = s.TrainingRewards(r);
  m.mean_reward = (rewards * r.mask.unsqueeze(-1)).sum().item<double>() /
                  std::max(1.0, r.mask.sum().item<double>() * s.n);
  m.reward_seconds = since(t);
  t = std::chrono::steady_clock::now();
  s.UpdateDiscriminator(r, &m);
  m.discriminator_seconds = since(t);
  t = std::chrono::steady_clock::now();
  s.PpoEpochs(r, rewards, &m);
  m.ppo_seconds = since(t);
  ++s.iteration;
  ++s.version;
  m.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return m;
}

IterationMetrics Learner::RunBcEpoch() {
  const auto start = std::chrono::steady_clock::now();
  Impl& s = *impl_;
  s.ReseedForIteration();
  IterationMetrics m;
  m.iteration = s.iteration + 1;
  const int batch = s.config.bc_offline_minibatch;
  s.bc->StartEpoch();
  while (!s.bc->EpochDone(batch)) {
    std::vector<BcSegment> segs;
    torch::Tensor final_hidden;
    const torch::Tensor loss = s.BcLoss(batch, &segs, &final_hidden);
    if (segs.empty()) break;
    s.ZeroGrad();
    loss.backward();
    s.policy_opt->step();  // the BC trainer does not clip
    s.CarryBcHidden(segs, final_hidden);
    m.bc_loss += loss.item<double>();
    ++m.updates;
  }
  if (m.updates > 0) m.bc_loss /= m.updates;
  ++s.iteration;
  ++s.version;
  m.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return m;
}

FlatWeights Learner::PolicyWeights() const { return FlattenModule(impl_->policy); }

std::vector<std::pair<std::string, std::vector<float>>> Learner::NamedParameterValues() const {
  std::vector<std::pair<std::string, std::vector<float>>> out;
  auto add = [&out](const std::string& prefix, const torch::nn::Module& module) {
    for (const auto& item : module.named_parameters(/*recurse=*/true)) {
      const torch::Tensor t = item.value().detach().to(torch::kCPU, torch::kFloat32).contiguous();
      const float* data = t.data_ptr<float>();
      out.emplace_back(prefix + item.key(), std::vector<float>(data, data + t.numel()));
    }
  };
  add("policy.", impl_->policy);
  add("critic.", impl_->critic);
  if (impl_->discriminator) add("discriminator.", *impl_->discriminator);
  return out;
}

double Learner::DemoActionAccuracy() const {
  Impl& s = *impl_;
  if (s.demos.steps() == 0) return 0.0;
  torch::NoGradGuard no_grad;
  const TeamLayout& layout = s.policy.layout();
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
    const torch::Tensor rows = Long(idx);
    const torch::Tensor obs = s.demos.obs.index_select(0, rows).view({L, B, s.f});
    const torch::Tensor act = s.demos.actions.index_select(0, rows).view({L, B, s.n});
    const PolicyOutput out = s.policy.Forward(obs, s.policy.InitialHidden(B));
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
int64_t Learner::version() const { return impl_->version; }
int64_t Learner::iteration() const { return impl_->iteration; }

}  // namespace mixture::learner
