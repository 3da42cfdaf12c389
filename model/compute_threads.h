// Compute threads of this process: LibTorch's intra-op pool and OpenBLAS's own pool. Small
// models are fastest with one thread of each (per-op overhead dominates); the 256-wide
// medium/hard models gain from a multi-threaded BLAS while LibTorch's own pool stays at one
// (two pools of two threads oversubscribe a 2-core machine). Figures: docs/benchmarks.md.
#pragma once

namespace mixture::model {

// Sets LibTorch's pool to `threads` and OpenBLAS's to `blas_threads`.
void SetComputeThreads(int threads, int blas_threads);
void SetComputeThreads(int threads);  // same count for both

// OpenBLAS's pool at `blas_threads` for the life of this object, then back to what it was (a
// serial stretch between the update's threads: the in-process rollout and evaluation). 0 or
// the current count changes nothing.
class ScopedBlasThreads {
 public:
  explicit ScopedBlasThreads(int blas_threads);
  ~ScopedBlasThreads();
  ScopedBlasThreads(const ScopedBlasThreads&) = delete;
  ScopedBlasThreads& operator=(const ScopedBlasThreads&) = delete;

 private:
  int previous_ = 0;
};

}  // namespace mixture::model
