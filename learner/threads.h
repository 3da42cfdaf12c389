// Compute threads of this process: LibTorch's intra-op pool and OpenBLAS's own pool. Small
// models are fastest with one thread of each (per-op overhead dominates); the 256-wide
// medium/hard models gain from a multi-threaded BLAS while LibTorch's own pool stays at one
// (two pools of two threads oversubscribe a 2-core machine). Figures: docs/benchmarks.md.
#pragma once

namespace mixture::learner {

// Sets LibTorch's pool to `threads` and OpenBLAS's (when present) to `blas_threads`.
void SetComputeThreads(int threads, int blas_threads);
void SetComputeThreads(int threads);  // same count for both

struct TrainerConfig;

// The BLAS thread count used when the user gives none: 1 when the fused update splits its
// minibatches over threads of its own (update_threads > 1) or the model is small (hidden <
// 128), else every core.
int DefaultBlasThreads(const TrainerConfig& config);

}  // namespace mixture::learner
