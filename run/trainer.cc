#include "learner/metrics_csv.h"
#include "run/trainer.h"

#include <charconv>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <sstream>
#include <vector>

#include <google/protobuf/text_format.h>

#include "checkpoint.pb.h"
#include "common/build_info.h"
#include "common/file_util.h"
#include "common/json.h"
#include "common/logging.h"
#include "common/rng.h"
#include "common/text_proto.h"
#include "config.pb.h"
#include "envs/demos/demo_gen.h"
#include "envs/demos/demo_io.h"
#include "envs/heuristics/kmeans.h"
#include "kernels/blas_info.h"
#include "actor/evaluator.h"
#include "learner/checkpoint.h"
#include "learner/learner.h"
#include "learner/run_start.h"
#include "actor/rollout_worker.h"
#include "learner/threads.h"
#include "model/weights_file.h"

namespace mixture::run {
namespace {

using Clock = std::chrono::steady_clock;

StatusOr<envs::Demonstrations> LoadDemos(const core::TrainerConfig& c,
                                         std::shared_ptr<const core::EnvSpec> spec,
                                         const std::string& dir) {
  ASSIGN_OR_RETURN(std::string path, PrepareDemoFile(c, spec, dir));
  return envs::ReadDemoFile(path, spec.get());
}

std::string TextOf(const google::protobuf::Message& m) {
  std::string out;
  google::protobuf::TextFormat::PrintToString(m, &out);
  return out;
}

std::string Fmt(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.6g", v);
  return buf;
}

class Run {
 public:
  explicit Run(const TrainOptions& o) : options_(o), dir_(o.out_dir) {}
  StatusOr<TrainSummary> Go();

 private:
  Status Setup();
  Status Restore();
  Status Evaluate(int64_t iteration, double* score, double* win_rate);
  Status SaveBest(double score);
  Status SaveState();
  Status WriteCsv();
  void Progress(const learner::IterationMetrics& m, double eval);
  StatusOr<learner::IterationMetrics> Step();
  std::string CsvRow(const learner::IterationMetrics& m, bool eval, double score, double win);
  StatusOr<TrainSummary> Finish();
  proto::CheckpointManifest Manifest() const;
  double Wall() const { return wall_before_ + std::chrono::duration<double>(Clock::now() - start_).count(); }

  TrainOptions options_;
  std::string dir_;
  core::TrainerConfig config_;
  proto::CheckpointManifest manifest_;  // of the state resumed from
  std::shared_ptr<const core::EnvSpec> spec_;
  envs::Demonstrations demos_;
  std::unique_ptr<learner::Learner> learner_;
  std::unique_ptr<actor::RolloutWorker> worker_;
  std::unique_ptr<actor::Evaluator> evaluator_;
  std::vector<std::string> csv_rows_;
  TrainSummary summary_;
  int64_t env_steps_ = 0;
  double best_ = 1e300;
  int64_t best_iteration_ = -1;
  double wall_before_ = 0;
  int rollout_blas_ = 0;  // learner::RolloutBlasThreads
  Clock::time_point start_ = Clock::now();
};

Status Run::Setup() {
  ASSIGN_OR_RETURN(learner::RunStart start, learner::OpenRunDirectory(dir_, options_.resume, options_.config,
                                                                     options_.update_threads));
  config_ = start.config;
  manifest_ = start.manifest;
  model::SetComputeThreads(options_.threads, options_.blas_threads > 0 ? options_.blas_threads
                                                                : learner::DefaultBlasThreads(config_));
  rollout_blas_ = learner::RolloutBlasThreads(config_, options_.blas_threads);
  ASSIGN_OR_RETURN(spec_, core::MakeEnvSpec(config_.preset));
  proto::TrainConfig resolved;
  ToProto(config_, &resolved);
  RETURN_IF_ERROR(WriteFileAtomically(dir_ + "/config.pbtxt", TextOf(resolved)));
  if (core::NeedsDemos(config_)) {
    ASSIGN_OR_RETURN(demos_, LoadDemos(config_, spec_, dir_));
  }
  ASSIGN_OR_RETURN(learner_, learner::Learner::Create(config_, spec_, core::NeedsDemos(config_) ? &demos_ : nullptr));
  if (config_.method != core::Method::kBcDc) {
    worker_ = std::make_unique<actor::RolloutWorker>(spec_, config_.model, config_.num_envs,
                                              config_.segment_length, config_.seed);
    RETURN_IF_ERROR(worker_->SetWeights(learner_->PolicyWeights(), learner_->version()));
  }
  evaluator_ = std::make_unique<actor::Evaluator>(spec_, config_.model);
  if (options_.resume) RETURN_IF_ERROR(Restore());
  return Status::Ok();
}

Status Run::Restore() {
  const proto::CheckpointManifest& m = manifest_;
  RETURN_IF_ERROR(learner::LoadCheckpoint(*learner_, m, dir_));
  env_steps_ = m.env_steps();
  best_ = m.best_steps_to_win();
  best_iteration_ = m.best_iteration();
  wall_before_ = m.wall_seconds();
  if (worker_) {
    actor::RolloutWorker::State ws;
    ws.calls = m.rollout_calls();
    ws.current_episodes.assign(m.env_episode_counters().begin(), m.env_episode_counters().end());
    RETURN_IF_ERROR(worker_->Restore(ws));
    RETURN_IF_ERROR(worker_->SetWeights(learner_->PolicyWeights(), learner_->version()));
  }
  // Keep the metrics rows up to the checkpoint.
  ASSIGN_OR_RETURN(csv_rows_, learner::MetricsCsvRowsUpTo(dir_ + "/metrics.csv", m.iteration()));
  LOG_INFO("resumed {} at iteration {} (policy version {})", dir_, m.iteration(), learner_->version());
  return Status::Ok();
}

proto::CheckpointManifest Run::Manifest() const {
  proto::CheckpointManifest m;
  m.set_format_version(1);
  ToProto(config_, m.mutable_config());
  m.set_iteration(learner_->iteration());
  m.set_policy_version(learner_->version());
  m.set_env_steps(env_steps_);
  m.set_best_steps_to_win(best_);
  m.set_best_iteration(best_iteration_);
  m.set_wall_seconds(Wall());
  if (worker_) {
    const actor::RolloutWorker::State ws = worker_->state();
    m.set_rollout_calls(ws.calls);
    for (uint64_t e : ws.current_episodes) m.add_env_episode_counters(e);
  }
  m.set_layout_hash(learner_->PolicyWeights().layout_hash);
  return m;
}

Status Run::SaveBest(double score) {
  const std::string staged = dir_ + "/best.tmp";
  RETURN_IF_ERROR(learner::RemoveTree(staged));
  RETURN_IF_ERROR(MakeDirs(staged));
  RETURN_IF_ERROR(model::WriteWeightsFile(staged + "/weights.bin", learner_->PolicyWeights()));
  proto::CheckpointManifest m = Manifest();
  m.set_eval_steps_to_win(score);
  RETURN_IF_ERROR(WriteFileAtomically(staged + "/manifest.pbtxt", TextOf(m)));
  return ReplaceDirectory(staged, dir_ + "/best");
}

Status Run::SaveState() { return learner::SaveCheckpoint(*learner_, Manifest(), dir_); }

Status Run::WriteCsv() {
  return WriteFileAtomically(dir_ + "/metrics.csv", learner::MetricsCsvText(csv_rows_));
}

Status Run::Evaluate(int64_t iteration, double* score, double* win_rate) {
  RETURN_IF_ERROR(evaluator_->SetWeights(learner_->PolicyWeights()));
  const actor::EvalResult r = evaluator_->Run(config_.eval_episodes,
                                       Rng::DeriveSeed(config_.seed, 50000 + iteration));
  *score = r.mean_length;
  *win_rate = r.win_rate;
  if (r.mean_length < best_) {  // strictly lower (§8.2)
    best_ = r.mean_length;
    best_iteration_ = iteration;
    RETURN_IF_ERROR(SaveBest(r.mean_length));
  }
  return Status::Ok();
}

void Run::Progress(const learner::IterationMetrics& m, double eval) {
  if (!options_.progress) return;
  const double rate = m.seconds > 0 ? m.env_steps / m.seconds : 0;
  std::fprintf(stderr,
               "it %4lld/%d | steps %8lld | pol %+.4f val %.4f bc %.3f mim %.4f disc %.3f | "
               "rollout len %5.2f | %6.0f steps/s %.2fs/it | eval %s (best %.2f @%lld)\n",
               static_cast<long long>(m.iteration), config_.iterations,
               static_cast<long long>(env_steps_), m.policy_loss, m.value_loss, m.bc_loss,
               m.mim_loss, m.discriminator_loss, m.rollout_length, rate, m.seconds,
               eval >= 0 ? Fmt(eval).c_str() : "-", best_, static_cast<long long>(best_iteration_));
}

// One iteration (rollout + update, or one BC epoch), timed.
StatusOr<learner::IterationMetrics> Run::Step() {
  learner::IterationMetrics m;
  const auto t0 = Clock::now();
  if (config_.method == core::Method::kBcDc) {
    m = learner_->RunBcEpoch();
  } else {
    std::vector<core::TrajectoryChunk> chunks;
    {
      const model::ScopedBlasThreads blas(rollout_blas_);
      chunks = worker_->Collect(config_.rollout_steps);
    }
    const double rollout = std::chrono::duration<double>(Clock::now() - t0).count();
    m = learner_->RunIteration(chunks);
    m.rollout_seconds = rollout;
    RETURN_IF_ERROR(worker_->SetWeights(learner_->PolicyWeights(), learner_->version()));
  }
  m.seconds = std::chrono::duration<double>(Clock::now() - t0).count();  // rollout + update
  env_steps_ += m.env_steps;
  return m;
}

std::string Run::CsvRow(const learner::IterationMetrics& m, bool eval, double score, double win) {
  return learner::MetricsCsvRow(learner_->iteration(), env_steps_, Wall(), m, eval, score, win);
}

// The final protocol (§8.4) on the best checkpoint, then summary.json.
StatusOr<TrainSummary> Run::Finish() {
  RETURN_IF_ERROR(WriteCsv());
  ASSIGN_OR_RETURN(core::FlatWeights best, model::ReadWeightsFile(dir_ + "/best/weights.bin"));
  RETURN_IF_ERROR(evaluator_->SetWeights(best));
  const actor::ProtocolResult p = evaluator_->RunProtocol(config_.eval_episodes, config_.final_repeats,
                                                   Rng::DeriveSeed(config_.seed, 90000));
  summary_.preset = config_.preset;
  summary_.method = core::MethodName(config_.method);
  summary_.seed = config_.seed;
  summary_.iterations = learner_->iteration();
  summary_.env_steps = env_steps_;
  summary_.wall_seconds = Wall();
  summary_.steps_to_win_mean = p.steps_to_win_mean;
  summary_.steps_to_win_std = p.steps_to_win_std;
  summary_.win_rate = p.win_rate;
  summary_.best_eval = best_;
  summary_.best_iteration = best_iteration_;
  RETURN_IF_ERROR(WriteFileAtomically(dir_ + "/summary.json", SummaryJson(summary_) + "\n"));
  return summary_;
}

// Steps: set up (or restore), evaluate the untrained policy, then per iteration: train,
// evaluate every eval_every, append the metrics row, save the resume state at evaluations;
// finally the §8.4 protocol.
StatusOr<TrainSummary> Run::Go() {
  RETURN_IF_ERROR(Setup());
  if (learner_->iteration() == 0) {
    double score = 0, win = 0;
    RETURN_IF_ERROR(Evaluate(0, &score, &win));
    summary_.initial_eval = score;
    csv_rows_.push_back("0,0,0,0,,,,,,,,,,," + Fmt(score) + "," + Fmt(win) + ",,,,");
    if (options_.progress) std::fprintf(stderr, "it    0 | untrained policy: eval %.3f\n", score);
  }
  int64_t done_here = 0;
  while (learner_->iteration() < config_.iterations) {
    ASSIGN_OR_RETURN(learner::IterationMetrics m, Step());
    const int64_t it = learner_->iteration();
    double score = -1, win = -1;
    const bool eval = it % config_.eval_every == 0 || it == config_.iterations;
    if (eval) RETURN_IF_ERROR(Evaluate(it, &score, &win));
    csv_rows_.push_back(CsvRow(m, eval, score, win));
    RETURN_IF_ERROR(WriteCsv());
    Progress(m, score);
    const bool stop = options_.stop_after > 0 && ++done_here >= options_.stop_after;
    if (eval || stop) RETURN_IF_ERROR(SaveState());
    if (stop && learner_->iteration() < config_.iterations) {
      summary_.iterations = learner_->iteration();
      summary_.env_steps = env_steps_;
      return summary_;
    }
  }
  return Finish();
}

}  // namespace

StatusOr<std::string> PrepareDemoFile(const core::TrainerConfig& c,
                                      std::shared_ptr<const core::EnvSpec> spec,
                                      const std::string& dir) {
  const bool comm = c.model.comm_size > 0;
  if (!c.demo_file.empty()) return c.demo_file;
  const std::string path = dir + (comm ? "/demos_comm.demo" : "/demos.demo");
  std::error_code ec;  // exists() without it throws on an unreadable directory
  if (!std::filesystem::exists(path, ec)) {
    LOG_INFO("generating {} heuristic demonstration steps for {}{}", c.demo_steps, c.preset,
             comm ? " with K-means messages" : "");
    ASSIGN_OR_RETURN(auto episodes, envs::GenerateDemos(spec, c.demo_steps, c.seed));
    auto header = envs::MakeDemoHeader(*spec, proto::DEMO_SOURCE_HEURISTIC, "heuristic", c.seed,
                                       comm ? core::kCommSize : 0);
    if (comm) RETURN_IF_ERROR(envs::AddHeuristicComm(*spec, &episodes, c.seed));
    RETURN_IF_ERROR(envs::WriteDemoFile(path, header, episodes));
  }
  return path;
}

Status WriteRunConfig(const core::TrainerConfig& config, const std::string& dir) {
  proto::TrainConfig resolved;
  ToProto(config, &resolved);
  return WriteFileAtomically(dir + "/config.pbtxt", TextOf(resolved));
}

StatusOr<core::TrainerConfig> LoadRunConfig(const std::string& path) {
  proto::TrainConfig file;
  RETURN_IF_ERROR(LoadTextProto(path, &file));
  ASSIGN_OR_RETURN(core::TrainerConfig c, core::ResolveTrainerConfig(file, "", ""));
  RETURN_IF_ERROR(core::ValidateTrainerConfig(c));
  return c;
}

StatusOr<TrainSummary> FinishRun(const core::TrainerConfig& config, const std::string& dir,
                                 TrainSummary s) {
  ASSIGN_OR_RETURN(std::shared_ptr<const core::EnvSpec> spec, core::MakeEnvSpec(config.preset));
  ASSIGN_OR_RETURN(core::FlatWeights best, model::ReadWeightsFile(dir + "/best/weights.bin"));
  actor::Evaluator evaluator(spec, config.model);
  RETURN_IF_ERROR(evaluator.SetWeights(best));
  const actor::ProtocolResult p = evaluator.RunProtocol(config.eval_episodes, config.final_repeats,
                                                 Rng::DeriveSeed(config.seed, 90000));
  s.preset = config.preset;
  s.method = core::MethodName(config.method);
  s.seed = config.seed;
  s.steps_to_win_mean = p.steps_to_win_mean;
  s.steps_to_win_std = p.steps_to_win_std;
  s.win_rate = p.win_rate;
  proto::CheckpointManifest best_manifest;
  if (LoadTextProto(dir + "/best/manifest.pbtxt", &best_manifest).ok()) {
    s.best_eval = best_manifest.eval_steps_to_win();
    s.best_iteration = best_manifest.iteration();
  }
  RETURN_IF_ERROR(WriteFileAtomically(dir + "/summary.json", SummaryJson(s) + "\n"));
  return s;
}

std::string SummaryJson(const TrainSummary& s) {
  JsonObject o;
  o.Add("preset", s.preset).Add("method", s.method).Add("seed", static_cast<long long>(s.seed));
  o.Add("iterations", static_cast<long long>(s.iterations))
      .Add("env_steps", static_cast<long long>(s.env_steps));
  o.Add("wall_seconds", s.wall_seconds).Add("steps_to_win_mean", s.steps_to_win_mean);
  o.Add("steps_to_win_std", s.steps_to_win_std).Add("win_rate", s.win_rate);
  o.Add("best_eval", s.best_eval).Add("best_iteration", static_cast<long long>(s.best_iteration));
  o.Add("commit", BuildCommit());  // the build that ran the final protocol
  o.Add("blas_core", kernels::BlasCoreName());  // the OpenBLAS kernels of this process
  return o.ToString();
}

std::string SummaryLine(const TrainSummary& s) {
  char line[256];
  std::snprintf(line, sizeof(line),
                "steps-to-win %.2f +- %.2f (win rate %.3f) after %lld iterations, %lld env steps, %.0f s",
                s.steps_to_win_mean, s.steps_to_win_std, s.win_rate,
                static_cast<long long>(s.iterations), static_cast<long long>(s.env_steps),
                s.wall_seconds);
  return line;
}

StatusOr<TrainSummary> Train(const TrainOptions& options) {
  Run run(options);
  return run.Go();
}

}  // namespace mixture::run
