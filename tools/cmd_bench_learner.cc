// `mixture bench learner`: seconds per training iteration (rollout + learner update) with the
// reference settings of a preset and method, where the time goes, an estimate of the learner's
// achieved GFLOP/s, and LibTorch's own matrix-multiply rate on this machine for comparison;
// `mixture bench gemm`: the fused passes' product shapes in OpenBLAS, SmallGemm and libxsmm,
// against the core's measured FMA peak.
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <memory>
#include <string>

#include <torch/torch.h>

#include "common/clock.h"
#include "common/json.h"
#include "kernels/blas_info.h"
#include "envs/demos/demo_gen.h"
#include "envs/demos/demo_io.h"
#include "envs/heuristics/kmeans.h"
#include <cblas.h>
#include "learner/fused_ppo.h"
#include "learner/learner.h"
#include "actor/rollout_worker.h"
#include "kernels/fma_peak.h"
#include "kernels/small_gemm.h"
#include "kernels/xsmm_gemm.h"
#include "learner/threads.h"
#include "core/trainer_config.h"
#include "tools/commands.h"

namespace mixture::tools {
namespace {

using Clock = std::chrono::steady_clock;

struct LearnerBenchFlags {
  std::string preset = "pp_easy", method = "mixture";
  int iterations = 5, envs = 0, threads = 1, blas_threads = 0, update_threads = 0;
  bool json = false;
  bool autograd = false;
};

// GFLOP/s of an m x k by k x n float matrix product, best of a few repeats.
double MatmulGflops(int64_t m, int64_t k, int64_t n) {
  const torch::Tensor a = torch::randn({m, k}), b = torch::randn({k, n});
  torch::Tensor c = torch::mm(a, b);
  int reps = std::max<int64_t>(1, 200000000 / (2 * m * k * n));
  const auto t = Clock::now();
  for (int i = 0; i < reps; ++i) c = torch::mm(a, b);
  return 2.0 * m * k * n * reps / SecondsSince(t) / 1e9;
}

// The reference config of --preset and --method with the flags' overrides, checked.
StatusOr<core::TrainerConfig> BenchConfig(const LearnerBenchFlags& f) {
  if (f.iterations < 2) return InvalidArgumentError("--iterations must be >= 2 (the first is warm-up)");
  if (f.threads <= 0) return InvalidArgumentError("--threads must be > 0");
  if (f.update_threads < 0) return InvalidArgumentError("--update-threads must be >= 0");
  ASSIGN_OR_RETURN(auto method, core::ParseMethod(f.method));
  if (method == core::Method::kBcDc) return InvalidArgumentError("bench learner: bc_dc has no online iteration");
  ASSIGN_OR_RETURN(auto config, core::ReferenceTrainerConfig(f.preset, method));
  if (f.envs > 0) config.num_envs = f.envs;
  if (f.autograd) config.fused_update = config.model.fused_sampling = false;
  if (f.update_threads > 0) config.update_threads = f.update_threads;
  RETURN_IF_ERROR(core::ValidateTrainerConfig(config));
  return config;
}

// config.demo_steps heuristic demonstration steps (with their messages when the model
// communicates).
StatusOr<envs::Demonstrations> BenchDemos(const std::shared_ptr<const core::EnvSpec>& spec,
                                          const core::TrainerConfig& config) {
  ASSIGN_OR_RETURN(auto episodes, envs::GenerateDemos(spec, config.demo_steps, 1));
  envs::Demonstrations demos;
  demos.header = envs::MakeDemoHeader(*spec, proto::DEMO_SOURCE_HEURISTIC, "heuristic", 1,
                                      config.model.comm_size);
  if (config.model.comm_size > 0) RETURN_IF_ERROR(envs::AddHeuristicComm(*spec, &episodes, 1));
  demos.episodes = std::move(episodes);
  return demos;
}

// Parameter uses per team step, for the FLOP estimate.
struct ParameterUses {
  int64_t params = 0;
  double per_team_step = 0, policy_per_team_step = 0;
};

// Parameters an agent of each class uses per step: its class's modules (names carry the
// class name) plus the shared ones (communication, the reverse model's projection); for the
// BC term only the policy's, without the reverse model.
ParameterUses CountParameterUses(const learner::Learner& learner, const core::EnvSpec& spec) {
  ParameterUses u;
  std::vector<double> uses(spec.classes.size(), 0.0), policy_uses(spec.classes.size(), 0.0);
  for (const auto& [name, values] : learner.NamedParameterValues()) {
    if (name.rfind("discriminator.", 0) == 0) continue;
    const double size = static_cast<double>(values.size());
    u.params += static_cast<int64_t>(values.size());
    const bool policy = name.rfind("policy.", 0) == 0 && name.find(".mim.") == std::string::npos;
    int owner = -1;
    for (size_t c = 0; c < spec.classes.size(); ++c) {
      if (name.find("." + spec.classes[c].name + "_") != std::string::npos) owner = static_cast<int>(c);
    }
    for (size_t c = 0; c < spec.classes.size(); ++c) {
      if (owner >= 0 && owner != static_cast<int>(c)) continue;
      uses[c] += size;
      if (policy) policy_uses[c] += size;
    }
  }
  for (size_t c = 0; c < spec.classes.size(); ++c) {
    u.per_team_step += uses[c] * spec.classes[c].count;
    u.policy_per_team_step += policy_uses[c] * spec.classes[c].count;
  }
  return u;
}

double ProcessCpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) + 1e-6 * (u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

// Seconds and counts summed over the timed iterations (the first is warm-up).
struct BenchTotals {
  double total = 0, rollout = 0, ppo = 0, disc = 0, rewards = 0, fwd = 0, bwd = 0, opt = 0;
  double cpu = 0;  // the process's CPU seconds (every thread): steadier than wall time on a shared machine
  int64_t steps = 0, updates = 0;
};

StatusOr<BenchTotals> TimeIterations(int iterations, const core::TrainerConfig& config, int rollout_blas,
                                     learner::Learner* learner, actor::RolloutWorker* worker) {
  BenchTotals b;
  for (int it = 0; it < iterations; ++it) {
    const auto t = Clock::now();
    const double cpu = ProcessCpuSeconds();
    std::vector<core::TrajectoryChunk> chunks;
    {
      const model::ScopedBlasThreads blas(rollout_blas);  // as train's in-process rollout
      chunks = worker->Collect(config.rollout_steps);
    }
    const double r = SecondsSince(t);
    const learner::IterationMetrics m = learner->RunIteration(chunks);
    RETURN_IF_ERROR(worker->SetWeights(learner->PolicyWeights(), learner->version()));
    if (it == 0) continue;  // warm-up
    b.total += SecondsSince(t);
    b.cpu += ProcessCpuSeconds() - cpu;
    b.rollout += r;
    b.ppo += m.ppo_seconds;
    b.fwd += m.ppo_forward_seconds;
    b.bwd += m.ppo_backward_seconds;
    b.opt += m.ppo_step_seconds;
    b.disc += m.discriminator_seconds;
    b.rewards += m.reward_seconds;
    b.steps += m.env_steps;
    b.updates += m.updates;
  }
  return b;
}

// The result as one JSON object (--json) or one line.
void PrintLearnerBench(const LearnerBenchFlags& f, const core::TrainerConfig& config,
                       const core::EnvSpec& spec, int blas, const ParameterUses& uses,
                       const BenchTotals& b) {
  const int n = f.iterations - 1;
  const double total = b.total, rollout = b.rollout, ppo = b.ppo;
  const int64_t steps = b.steps, updates = b.updates;
  // Forward + backward ~ 6 FLOPs per parameter use; every team step is seen once per epoch;
  // the BC term (medium / hard) adds bc_minibatch segments of segment_length steps per update
  // (an upper bound: short segments are padded).
  const double ppo_flops = 6.0 * uses.per_team_step * static_cast<double>(steps) * config.epochs;
  const bool bc_in_step = config.combined && config.bc_weight > 0;
  const double bc_flops = bc_in_step ? 6.0 * uses.policy_per_team_step * static_cast<double>(updates) *
                                           config.bc_minibatch * config.segment_length
                                     : 0.0;
  const double ppo_gflops = (ppo_flops + bc_flops) / ppo / 1e9;
  const int h = config.model.hidden;
  const double mm_layer = MatmulGflops(config.minibatch_segments * spec.num_agents(), h, 3 * h);
  const double mm_big = MatmulGflops(1024, 1024, 1024);
  JsonObject o;
  o.Add("preset", f.preset).Add("method", f.method).Add("num_envs", config.num_envs);
  o.Add("fused_update", learner::FusedPpo::Supports(config));
  o.Add("threads", f.threads).Add("blas_threads", blas).Add("update_threads", config.update_threads).Add("seconds_per_iteration", total / n);
  o.Add("cpu_seconds_per_iteration", b.cpu / n).Add("blas_core", kernels::BlasCoreName());
  o.Add("env_steps_per_second", steps / total).Add("rollout_seconds", rollout / n);
  o.Add("reward_seconds", b.rewards / n).Add("discriminator_seconds", b.disc / n);
  o.Add("ppo_seconds", ppo / n).Add("updates_per_iteration", static_cast<double>(updates) / n);
  const double per_update = 1e3 / std::max<int64_t>(1, updates);
  o.Add("ms_per_update", ppo * per_update).Add("forward_ms_per_update", b.fwd * per_update);
  o.Add("backward_ms_per_update", b.bwd * per_update).Add("optimizer_ms_per_update", b.opt * per_update);
  o.Add("parameters", static_cast<long long>(uses.params));
  o.Add("gflop_per_update", (ppo_flops + bc_flops) / std::max<int64_t>(1, updates) / 1e9);
  o.Add("ppo_gflops_estimate", ppo_gflops).Add("matmul_gflops_layer_shape", mm_layer);
  o.Add("matmul_gflops_1024", mm_big);
  if (f.json) {
    std::printf("%s\n", o.ToString().c_str());
  } else {
    std::printf("%s %s: %.3f s/iteration (%.0f env steps/s; rollout %.3f s, PPO %.3f s = %.0f "
                "updates x %.2f ms); learner ~%.2f GFLOP/s vs matmul %.1f (layer shape) / %.1f "
                "(1024^3) GFLOP/s\n", f.preset.c_str(), f.method.c_str(), total / n, steps / total,
                rollout / n, ppo / n, static_cast<double>(updates) / n,
                1e3 * ppo / std::max<int64_t>(1, updates), ppo_gflops, mm_layer, mm_big);
  }
}

Status RunLearnerBench(const LearnerBenchFlags& f) {
  ASSIGN_OR_RETURN(core::TrainerConfig config, BenchConfig(f));
  const int blas = f.blas_threads > 0 ? f.blas_threads : learner::DefaultBlasThreads(config);
  model::SetComputeThreads(f.threads, blas);
  ASSIGN_OR_RETURN(auto spec, core::MakeEnvSpec(f.preset));
  ASSIGN_OR_RETURN(envs::Demonstrations demos, BenchDemos(spec, config));
  ASSIGN_OR_RETURN(auto learner, learner::Learner::Create(config, spec, &demos));
  actor::RolloutWorker worker(spec, config.model, config.num_envs, config.segment_length, 1);
  const ParameterUses uses = CountParameterUses(*learner, *spec);
  const int rollout_blas = learner::RolloutBlasThreads(config, f.blas_threads);
  ASSIGN_OR_RETURN(const BenchTotals totals, TimeIterations(f.iterations, config, rollout_blas, learner.get(), &worker));
  PrintLearnerBench(f, config, *spec, blas, uses, totals);
  return Status::Ok();
}

struct GemmBenchFlags {
  int hidden = 64, rows = 128;
  double seconds = 0.2;
  bool json = false;
};

// Nanoseconds per call of `fn`, best of 3 rounds of about `seconds` / 3 each.
template <typename Fn>
double NanosPerCall(double seconds, Fn&& fn) {
  double best = 1e30;
  for (int round = 0; round < 3; ++round) {
    int64_t calls = 0;
    const auto t = Clock::now();
    do {
      for (int i = 0; i < 16; ++i) fn();
      calls += 16;
    } while (SecondsSince(t) < seconds / 3);
    best = std::min(best, SecondsSince(t) * 1e9 / calls);
  }
  return best;
}

struct GemmShape {
  const char* name;
  bool ta, tb;
  int m, n, k;
};

// One shape by OpenBLAS, SmallGemm and libxsmm (one thread each): a JSON row, printed too
// unless `json`. `peak`: the core's FMA GFLOP/s (0 where unknown).
JsonObject MeasureShape(const GemmShape& s, double seconds, double peak, bool json) {
  std::vector<float> a(static_cast<size_t>(s.m) * s.k, 0.5f), b(static_cast<size_t>(s.n) * s.k, 0.25f);
  std::vector<float> c(static_cast<size_t>(s.m) * s.n, 0.0f);
  const int lda = s.ta ? s.m : s.k, ldb = s.tb ? s.k : s.n, ldc = s.n;
  const double blas = NanosPerCall(seconds, [&] {
    cblas_sgemm(CblasRowMajor, s.ta ? CblasTrans : CblasNoTrans, s.tb ? CblasTrans : CblasNoTrans, s.m, s.n,
                s.k, 1.0f, a.data(), lda, b.data(), ldb, 1.0f, c.data(), ldc);
  });
  const double small = NanosPerCall(seconds, [&] {
    kernels::SmallGemm(s.ta, s.tb, s.m, s.n, s.k, 1.0f, a.data(), lda, b.data(), ldb, 1.0f, c.data(), ldc);
  });
  const bool jit = kernels::XsmmGemm(s.ta, s.tb, s.m, s.n, s.k, 1.0f, a.data(), lda, b.data(), ldb, 1.0f,
                                     c.data(), ldc);
  const double xsmm = !jit ? -1 : NanosPerCall(seconds, [&] {
    kernels::XsmmGemm(s.ta, s.tb, s.m, s.n, s.k, 1.0f, a.data(), lda, b.data(), ldb, 1.0f, c.data(), ldc);
  });
  const double flops = 2.0 * s.m * s.n * s.k;
  const double of_peak = peak > 0 ? flops / blas / peak : 0.0;
  const bool used = kernels::SmallGemmPreferred(s.ta, s.tb, s.m, s.n, s.k);
  JsonObject row;
  row.Add("m", s.m).Add("n", s.n).Add("k", s.k).Add("blas_ns", blas).Add("small_ns", small).Add("xsmm_ns", xsmm);
  row.Add("blas_gflops", flops / blas).Add("small_gflops", flops / small).Add("speedup", blas / small);
  row.Add("blas_of_peak", of_peak).Add("xsmm_over_small", jit ? xsmm / small : -1);
  row.Add("fused_passes_use", used ? "small" : "blas");
  if (!json) {
    std::printf("%-18s m %4d n %4d k %4d: BLAS %8.0f ns (%5.1f GFLOP/s, %3.0f %% of peak), small %8.0f ns "
                "(%5.1f GFLOP/s), libxsmm %8.0f ns (%5.1f GFLOP/s); small %.2fx BLAS, libxsmm %.2fx small's time; "
                "the passes use %s\n",
                s.name, s.m, s.n, s.k, blas, flops / blas, 100 * of_peak, small, flops / small, xsmm,
                jit ? flops / xsmm : 0.0, blas / small, jit ? xsmm / small : -1.0, used ? "small" : "BLAS");
  }
  return row;
}

// The fused passes' product shapes at hidden size h and `rows` rows, each against the core's
// measured FMA peak (kernels/fma_peak.h): how far any kernel could still go.
Status RunGemmBench(const GemmBenchFlags& f) {
  if (f.hidden <= 0 || f.rows <= 0) return InvalidArgumentError("--hidden and --rows must be > 0");
  if (f.seconds <= 0) return InvalidArgumentError("--seconds must be > 0");
  if (!kernels::SmallGemmEnabled()) return FailedPreconditionError("bench gemm: SmallGemm is off (no AVX2 + FMA, or MIXTURE_SMALL_GEMM=0)");
  model::SetComputeThreads(1, 1);  // both single-threaded, as in the update threads
  const int h = f.hidden, r = f.rows;
  const GemmShape shapes[] = {
      {"encoder x W^T", false, true, r, h, 24},       {"gates x W^T", false, true, r, 3 * h, h},
      {"GRU step h W^T", false, true, 8, 3 * h, h},    {"GRU step h W^T", false, true, 4, 3 * h, h},
      {"GRU rows/8 h W^T", false, true, std::max(1, r / 8), 3 * h, h},  // a step of 8-step segments
      {"GRU step dg W", false, false, 8, h, 3 * h},    {"dW = dy^T x", true, false, 3 * h, h, r},
      {"dx = dy W", false, false, r, h, 3 * h},        {"head x W^T", false, true, r, 10, h},
  };
  const double peak256 = kernels::FmaPeakGflops(f.seconds), peak512 = kernels::FmaPeak512Gflops(f.seconds);
  const double peak = std::max(peak256, peak512);  // shares against the widest FMAs the CPU has
  const std::string blas_core = kernels::BlasCoreName();
  JsonObject out;
  out.Add("hidden", h).Add("rows", r).Add("fma_peak_gflops", peak).Add("fma_peak_avx2_gflops", peak256);
  out.Add("fma_peak_avx512_gflops", peak512).Add("blas_core", blas_core);
  if (!f.json) {
    std::printf("one core's FMA peak (12 chains of FMAs): AVX2 %.1f GFLOP/s, AVX-512 %.1f GFLOP/s "
                "(0: no AVX-512F); OpenBLAS kernels: %s\n", peak256, peak512, blas_core.c_str());
  }
  for (const GemmShape& s : shapes) {
    out.Add(std::string(s.name) + " m" + std::to_string(s.m), MeasureShape(s, f.seconds, peak, f.json));
  }
  if (f.json) std::printf("%s\n", out.ToString().c_str());
  return Status::Ok();
}

}  // namespace

void RegisterLearnerBench(CLI::App* bench, Status* result) {
  auto f = std::make_shared<LearnerBenchFlags>();
  auto* cmd = bench->add_subcommand("learner", "seconds per training iteration and GFLOP/s");
  cmd->add_option("--preset", f->preset, "environment preset")->capture_default_str();
  cmd->add_option("--method", f->method, "mixture|ma_gail|nc_ma_gail|marl")->capture_default_str();
  cmd->add_option("--iterations", f->iterations, "iterations (the first is warm-up)")->capture_default_str();
  cmd->add_option("--envs", f->envs, "env copies (default: the reference config's)");
  cmd->add_option("--threads", f->threads, "LibTorch threads")->capture_default_str();
  cmd->add_option("--blas-threads", f->blas_threads, "OpenBLAS threads (0 = as train)")
      ->capture_default_str();
  cmd->add_option("--update-threads", f->update_threads, "threads per PPO minibatch (0 = the config's, 2)")
      ->capture_default_str();
  cmd->add_flag("--autograd", f->autograd,
                "LibTorch operators everywhere (fused_update: false), for comparison");
  cmd->add_flag("--json", f->json, "print one JSON object");
  cmd->callback([f, result] { *result = RunLearnerBench(*f); });

  auto g = std::make_shared<GemmBenchFlags>();
  auto* gemm = bench->add_subcommand("gemm", "the fused passes' matrix products: OpenBLAS, SmallGemm and libxsmm, against the FMA peak");
  gemm->add_option("--hidden", g->hidden, "hidden size (64 easy, 256 medium)")->capture_default_str();
  gemm->add_option("--rows", g->rows, "rows of a minibatch's products")->capture_default_str();
  gemm->add_option("--seconds", g->seconds, "time per measurement")->capture_default_str();
  gemm->add_flag("--json", g->json, "print one JSON object");
  gemm->callback([g, result] { *result = RunGemmBench(*g); });
}

}  // namespace mixture::tools
