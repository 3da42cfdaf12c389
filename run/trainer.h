// The in-process training run: one RolloutWorker and one Learner in this process, evaluation
// every `eval_every` iterations with best-checkpoint selection (§8.2), resumable state, and the
// final §8.4 protocol on the best checkpoint. Writes into the run directory:
//   config.pbtxt    the resolved TrainerConfig
//   demos.demo      heuristic demonstrations (when no demo_file is given)
//   metrics.csv     one row per iteration (rewritten atomically)
//   best/           weights.bin + manifest.pbtxt of the best evaluation so far
//   state/          everything --resume needs (written at every evaluation and at the end)
//   summary.json    preset, method, seed, iterations, env_steps, wall_seconds,
//                   steps_to_win_mean, steps_to_win_std, win_rate
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "common/status.h"
#include "core/env_spec.h"
#include "core/trainer_config.h"

namespace mixture::run {

struct TrainSummary {
  std::string preset, method;
  uint64_t seed = 0;
  int64_t iterations = 0;
  int64_t env_steps = 0;
  double wall_seconds = 0;
  double steps_to_win_mean = 0, steps_to_win_std = 0, win_rate = 0;
  double best_eval = 0;
  int64_t best_iteration = 0;
  double initial_eval = 0;  // the untrained policy's evaluation (iteration 0)
  std::vector<double> repeat_means;  // the final protocol's per-repeat means
  // What it takes to rerun the cell (issue 31 §1), filled by FinishRun: RUN/command.txt's
  // first command, the CPU, and the demonstration file (path, CRC-32, size, where it came from).
  std::string command, cpu;
  std::string demo_file, demo_crc32, demo_origin;
  int64_t demo_bytes = 0;
};

struct TrainOptions {
  core::TrainerConfig config;     // ignored with resume (read from DIR/state)
  std::string out_dir;
  bool resume = false;
  bool progress = true;     // one line per iteration on stderr
  // Stop after this many iterations in this call (0 = run to config.iterations); state is saved.
  int64_t stop_after = 0;
  int threads = 1;          // LibTorch threads
  int blas_threads = 0;     // OpenBLAS threads; 0 = DefaultBlasThreads(config)
  int update_threads = 0;   // > 0: overrides config.update_threads (also on resume)
};

StatusOr<TrainSummary> Train(const TrainOptions& options);

// The demonstration file of a run: config.demo_file, or heuristic demos generated once into
// `dir` (demos.demo / demos_comm.demo). Returns its path.
StatusOr<std::string> PrepareDemoFile(const core::TrainerConfig& config,
                                      std::shared_ptr<const core::EnvSpec> spec,
                                      const std::string& dir);
// Writes `config` as dir/config.pbtxt (atomically).
Status WriteRunConfig(const core::TrainerConfig& config, const std::string& dir);
// Loads a run's resolved config (dir/config.pbtxt), or a TrainConfig file.
StatusOr<core::TrainerConfig> LoadRunConfig(const std::string& path);
// The §8.4 protocol on dir/best and dir/summary.json; `summary` carries the run's counters.
// RUN/command.txt: the command that started the run (first line, written once), then one
// "resumed: <command>" line per --resume.
Status RecordCommand(const std::string& dir, bool resume);

StatusOr<TrainSummary> FinishRun(const core::TrainerConfig& config, const std::string& dir,
                                 TrainSummary summary);

// summary.json's text.
std::string SummaryJson(const TrainSummary& summary);
// One line for people: "steps-to-win M +- S (win rate W) after I iterations, E env steps, T s".
std::string SummaryLine(const TrainSummary& summary);

}  // namespace mixture::run
