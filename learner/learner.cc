// Learner: creation, one online iteration (rewards, discriminator, PPO epochs through the
// update backend) and one offline BC epoch. Demonstrations: learner_demos.cc; checkpoints:
// learner_state.cc; the passes: autograd_backend.cc / fused_backend.cc.
#include "learner/learner.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <numeric>
#include <optional>

#include "common/clock.h"
#include "common/logging.h"
#include "learner/fused_ppo.h"
#include "learner/learner_impl.h"
#include "learner/losses.h"
#include "model/module_weights.h"

namespace mixture::learner {
namespace {

Status CheckDemos(const core::TrainerConfig& config, const envs::Demonstrations* demos) {
  if (core::NeedsDemos(config) && (demos == nullptr || demos->episodes.empty())) {
    return FailedPreconditionError(std::string("method ") + core::MethodName(config.method) +
                                   " needs demonstrations");
  }
  if (demos && config.model.comm_size > 0 && !demos->header.with_comm()) {
    return InvalidArgumentError("method " + std::string(core::MethodName(config.method)) +
                                " needs demonstrations with messages (demos generate --with-comm)");
  }
  return Status::Ok();
}

// Parameter groups (§5.8): by default everything that should learn is optimised; Q2 leaves the
// attention and reverse models out under the PPO / BC trainers. The clip covers every
// agent-group parameter (§7.1), trained or not (Q2).
void MakeOptimizers(TrainingState& s) {
  const core::TrainerConfig& config = s.config;
  if (s.discriminator) {
    s.discriminator_opt = std::make_unique<Adam>(s.discriminator->parameters(), config.discriminator_lr);
  }
  std::vector<torch::Tensor> policy_params = s.policy.core_parameters();
  if (!(config.q2_untrained_comm_modules && !config.combined)) {
    for (const auto& p : s.policy.comm_parameters()) policy_params.push_back(p);
    for (const auto& p : s.policy.reverse_parameters()) policy_params.push_back(p);
  }
  std::vector<torch::Tensor> critic_params = s.critic.parameters();
  if (config.combined) {
    std::vector<torch::Tensor> all = policy_params;
    all.insert(all.end(), critic_params.begin(), critic_params.end());
    s.policy_opt = std::make_unique<Adam>(all, config.lr);
    s.clipped = all;
    return;
  }
  s.policy_opt = std::make_unique<Adam>(policy_params, config.lr);
  if (config.critic_lr > 0) {
    s.critic_opt = std::make_unique<Adam>(critic_params, config.critic_lr);
  }
  s.clipped = s.policy.parameters();
  s.clipped.insert(s.clipped.end(), critic_params.begin(), critic_params.end());
}

// The expert set, the discriminator's sampling order and the BC sampler; refuses too few.
Status SetUpDemos(TrainingState& s, const envs::Demonstrations& demos) {
  const core::TrainerConfig& config = s.config;
  s.demos = MakeDemoTensors(*s.spec, demos.episodes, config.model.comm_size);
  s.demo_order.resize(s.demos.steps());
  std::iota(s.demo_order.begin(), s.demo_order.end(), 0);
  s.rng.Shuffle(s.demo_order.data(), s.demos.steps());
  s.bc = std::make_unique<BcSampler>(s.demos.lengths, config.segment_length, s.n * s.h,
                                     Rng::DeriveSeed(config.seed, 15));
  const bool bc_active = config.method == core::Method::kBcDc || (config.combined && config.bc_weight > 0);
  const int batch = config.method == core::Method::kBcDc ? config.bc_offline_minibatch : config.bc_minibatch;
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
  return Status::Ok();
}

}  // namespace

torch::Tensor LongTensor(const std::vector<int64_t>& v) { return torch::tensor(v, torch::kInt64); }

TrainingState::TrainingState(const core::TrainerConfig& c, std::shared_ptr<const core::EnvSpec> s)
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

StatusOr<std::unique_ptr<Learner>> Learner::Create(const core::TrainerConfig& config,
                                                   std::shared_ptr<const core::EnvSpec> spec,
                                                   const envs::Demonstrations* demos) {
  RETURN_IF_ERROR(core::ValidateTrainerConfig(config));
  RETURN_IF_ERROR(CheckDemos(config, demos));
  torch::manual_seed(Rng::DeriveSeed(config.seed, 10));
  auto impl = std::make_unique<Impl>(config, spec);
  Impl& s = *impl;
  if (config.model.discriminator != core::DiscriminatorKind::kNone) {
    s.discriminator = std::make_shared<model::Discriminator>(*spec, config.model, Rng::DeriveSeed(config.seed, 14));
  }
  MakeOptimizers(s);
  s.backend = FusedPpo::Supports(config) ? MakeFusedBackend(s) : MakeAutogradBackend(s);
  if (demos != nullptr && !demos->episodes.empty()) RETURN_IF_ERROR(SetUpDemos(s, *demos));
  return std::unique_ptr<Learner>(new Learner(std::move(impl)));
}

void TrainingState::ReseedForIteration() {
  const uint64_t base = Rng::DeriveSeed(config.seed, 1000 + static_cast<uint64_t>(iteration));
  rng.Seed(Rng::DeriveSeed(base, 0));
  policy.Seed(Rng::DeriveSeed(base, 1));
  critic.Seed(Rng::DeriveSeed(base, 2));
  if (discriminator) discriminator->Seed(Rng::DeriveSeed(base, 3));
  if (bc) bc->Reseed(Rng::DeriveSeed(base, 4));
}

PackedRollout TrainingState::Pack(const std::vector<core::TrajectoryChunk>& chunks) const {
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
    const core::TrajectoryChunk& c = chunks[e];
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
torch::Tensor TrainingState::TrainingRewards(const PackedRollout& r) {
  torch::NoGradGuard no_grad;
  torch::Tensor raw = discriminator ? backend->DiscriminatorRewards(r) : r.env_rewards.clone();
  raw = raw.contiguous();
  torch::Tensor out = torch::zeros_like(raw);
  const float* mask = r.mask.data_ptr<float>();
  std::vector<int64_t> rows;
  for (int64_t e = 0; e < r.E; ++e) {
    for (int64_t t = 0; t < r.T && mask[t * r.E + e] > 0; ++t) rows.push_back(t * r.E + e);
  }
  std::vector<float> stream(rows.size() * n);
  const float* src = raw.data_ptr<float>();
  for (size_t j = 0; j < rows.size(); ++j) std::memcpy(&stream[j * n], src + rows[j] * n, sizeof(float) * n);
  normalizer.Normalize(stream.data(), static_cast<int64_t>(rows.size()));
  float* dst = out.data_ptr<float>();
  for (size_t j = 0; j < rows.size(); ++j) std::memcpy(dst + rows[j] * n, &stream[j * n], sizeof(float) * n);
  return out;
}

// One pass over a shuffle of the rollout's valid steps in minibatches, each against the next
// expert steps of demo_order (reshuffled when it runs out).
void TrainingState::UpdateDiscriminator(const PackedRollout& r, IterationMetrics* m) {
  if (!discriminator) return;
  const torch::Tensor valid = r.mask.reshape({-1}).nonzero().squeeze(1).contiguous();
  const int64_t* valid_rows = valid.data_ptr<int64_t>();
  const int64_t steps = valid.size(0), mb = config.discriminator_minibatch;
  std::vector<int64_t> perm(steps);
  std::iota(perm.begin(), perm.end(), 0);
  rng.Shuffle(perm.data(), steps);
  std::vector<int64_t> policy_rows(mb);
  const int64_t demo_steps = demos.steps();
  int updates = 0;
  for (int64_t b = 0; b + mb <= steps && mb <= demo_steps; b += mb) {
    if (demo_ptr + mb > demo_steps) {
      demo_ptr = 0;
      rng.Shuffle(demo_order.data(), demo_steps);
    }
    for (int64_t j = 0; j < mb; ++j) policy_rows[j] = valid_rows[perm[b + j]];
    const DiscriminatorStats st = backend->DiscriminatorStep(r, policy_rows.data(), demo_order.data() + demo_ptr, mb);
    demo_ptr += mb;
    m->discriminator_loss += st.loss;
    m->policy_prob += st.policy_prob;
    m->expert_prob += st.expert_prob;
    ++updates;
  }
  if (updates > 0) {
    m->discriminator_loss /= updates;
    m->policy_prob /= updates;
    m->expert_prob /= updates;
  }
}

void TrainingState::ZeroGrad() {
  // Also the modules outside the optimisers (Q2), whose gradients enter the clip norm.
  policy.zero_grad();
  critic.zero_grad();
}

torch::Tensor TrainingState::BcLoss(int batch, std::vector<BcSegment>* segs,
                                    torch::Tensor* final_hidden) {
  *segs = bc->Next(batch);
  if (segs->empty()) return torch::zeros({});
  SegmentRows mb;
  BuildBcRows(*segs, &mb);
  const int64_t L = mb.L, B = mb.B;
  torch::Tensor mask = torch::zeros({L, B});
  torch::Tensor h0 = torch::empty({B, n, h});
  for (int64_t b = 0; b < B; ++b) {
    mask.narrow(1, b, 1).narrow(0, 0, mb.lengths[b]).fill_(1.0f);
    std::memcpy(h0[b].data_ptr<float>(), bc->hidden((*segs)[b].segment), sizeof(float) * n * h);
  }
  const torch::Tensor rows = LongTensor(mb.rows);
  const torch::Tensor obs = demos.obs.index_select(0, rows).view({L, B, f});
  const torch::Tensor act = demos.actions.index_select(0, rows).view({L, B, n});
  const torch::Tensor msg = k > 0 ? demos.messages.index_select(0, rows).view({L, B, n}) : torch::Tensor();
  model::PolicyOutput out = policy.Forward(obs, h0);
  *final_hidden = out.hidden.detach();
  return learner::BcLoss(policy.LogProb(out.logits, act, msg), mask);
}

void TrainingState::CarryBcHidden(const std::vector<BcSegment>& segs,
                                  const torch::Tensor& final_hidden) {
  const torch::Tensor hid = final_hidden.contiguous();
  for (size_t b = 0; b < segs.size(); ++b) {
    if (segs[b].next_segment < 0) continue;
    const int64_t row = static_cast<int64_t>(b) % hid.size(0);
    std::memcpy(bc->hidden(segs[b].next_segment), hid[row].data_ptr<float>(), sizeof(float) * n * h);
  }
}

// Rows (into the flattened [T * E] rollout) of a minibatch of segments, padded to the longest
// segment by repeating its last step.
void BuildSegmentRows(const PackedRollout& r, const int64_t* segments, int64_t batch, SegmentRows* out) {
  out->B = batch;
  out->L = 0;
  for (int64_t b = 0; b < batch; ++b) out->L = std::max(out->L, r.seg_length[segments[b]]);
  out->rows.resize(out->L * batch);
  out->lengths.resize(batch);
  out->segments = segments;
  for (int64_t b = 0; b < batch; ++b) {
    const int64_t s = segments[b];
    out->lengths[b] = r.seg_length[s];
    for (int64_t t = 0; t < out->L; ++t) {
      out->rows[t * batch + b] = (r.seg_start[s] + std::min(t, r.seg_length[s] - 1)) * r.E + r.seg_env[s];
    }
  }
}

void BuildBcRows(const std::vector<BcSegment>& segs, SegmentRows* out) {
  out->B = static_cast<int64_t>(segs.size());
  out->L = 0;
  for (const BcSegment& s : segs) out->L = std::max<int64_t>(out->L, s.length);
  out->rows.resize(out->L * out->B);
  out->lengths.resize(out->B);
  out->segments = nullptr;
  for (int64_t b = 0; b < out->B; ++b) {
    out->lengths[b] = segs[b].length;
    for (int64_t t = 0; t < out->L; ++t) {
      out->rows[t * out->B + b] = segs[b].first_step + std::min<int64_t>(t, segs[b].length - 1);
    }
  }
}

// Each epoch: values and GAE with the current critic, a fresh shuffle of the segments, then one
// update per full minibatch (the remainder is dropped, §7.1).
void TrainingState::PpoEpochs(const PackedRollout& r, const torch::Tensor& rewards, IterationMetrics* m) {
  const int64_t S = static_cast<int64_t>(r.seg_env.size()), B = config.minibatch_segments;
  std::vector<int64_t> order(S);
  std::iota(order.begin(), order.end(), 0);
  SegmentRows mb;
  for (int epoch = 0; epoch < config.epochs; ++epoch) {
    torch::Tensor adv, targets;
    {
      torch::NoGradGuard no_grad;
      std::tie(adv, targets) = ComputeGae(rewards, backend->Values(r), r.terminals, config.gamma, config.gae_lambda);
    }
    rng.Shuffle(order.data(), S);
    for (int64_t g = 0; g + B <= S; g += B) {
      BuildSegmentRows(r, order.data() + g, B, &mb);
      backend->PpoMinibatch(r, mb, adv, targets, m);
    }
  }
  if (m->updates > 0) {
    m->policy_loss /= m->updates;
    m->value_loss /= m->updates;
    m->mim_loss /= m->updates;
    m->bc_loss /= m->updates;
  }
}

IterationMetrics Learner::RunIteration(const std::vector<core::TrajectoryChunk>& chunks) {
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
  auto t = std::chrono::steady_clock::now();
  const PackedRollout r = s.Pack(chunks);
  const torch::Tensor rewards = s.TrainingRewards(r);
  m.mean_reward = (rewards * r.mask.unsqueeze(-1)).sum().item<double>() /
                  std::max(1.0, r.mask.sum().item<double>() * s.n);
  m.reward_seconds = SecondsSince(t);
  t = std::chrono::steady_clock::now();
  s.UpdateDiscriminator(r, &m);
  m.discriminator_seconds = SecondsSince(t);
  t = std::chrono::steady_clock::now();
  s.PpoEpochs(r, rewards, &m);
  m.ppo_seconds = SecondsSince(t);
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
    const std::optional<double> loss = s.backend->BcMinibatch(batch);
    if (!loss) break;
    m.bc_loss += *loss;
    ++m.updates;
  }
  if (m.updates > 0) m.bc_loss /= m.updates;
  ++s.iteration;
  ++s.version;
  m.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return m;
}

core::FlatWeights Learner::PolicyWeights() const { return model::FlattenModule(impl_->policy); }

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

int64_t Learner::version() const { return impl_->version; }
int64_t Learner::iteration() const { return impl_->iteration; }

}  // namespace mixture::learner
