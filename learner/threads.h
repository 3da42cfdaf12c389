// Compute threads of this process: LibTorch's intra-op pool and OpenBLAS's own pool. The models
// are small, so one thread per process is fastest (docs/benchmarks.md); extra cores go to
// more processes (actors) instead.
#pragma once

namespace mixture::learner {

// Sets LibTorch's and (when present) OpenBLAS's thread counts. Call before heavy work.
void SetComputeThreads(int threads);

}  // namespace mixture::learner
