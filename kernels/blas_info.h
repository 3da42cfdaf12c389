// Which OpenBLAS kernel set this process runs ("Haswell", "SkylakeX", "Zen", ...): OpenBLAS picks
// it when it loads, from the CPU or from OPENBLAS_CORETYPE. The products' speed depends on it
// (AVX-512 kernels run twice as fast as the AVX2 ones on a core with 512-bit FMA units), so
// benchmarks and training summaries record it beside their timings.
#pragma once

#include <string>

namespace mixture::kernels {

// The kernel set's name as OpenBLAS gives it, trimmed; "unknown" where it gives none.
std::string BlasCoreName();

}  // namespace mixture::kernels
