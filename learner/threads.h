// Compute threads of this process: LibTorch's intra-op pool and OpenBLAS's own pool. Small
// models are fastest with one thread of each (per-op overhead dominates); the 256-wide
// medium/hard models gain from a multi-threaded BLAS while LibTorch's own pool stays at one
// (two pools of two threads oversubscribe a 2-core machine). Figures: docs/benchmarks.md.
#pragma once

namespace mixture::learner {

// Sets LibTorch's pool to `threads` and OpenBLAS's (when present) to `blas_threads`.
void SetComputeThreads(int threads, int blas_threads);
void SetComputeThreads(int threads);  // same count for both

// The BLAS thread count used when the user gives none: every core for hidden >= 128, else 1.
int DefaultBlasThreads(int hidden);

}  // namespace mixture::learner
