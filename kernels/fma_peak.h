// The core's single-precision multiply-add peak, measured: twelve independent chains of AVX2
// fused multiply-adds (two 256-bit FMA units of four cycles' latency need at least eight in
// flight), so a product's GFLOP/s can be read against what this core can do at all.
#pragma once

namespace mixture::kernels {

// GFLOP/s of one thread (8 lanes x 2 flops per FMA), the best of three rounds of about
// `seconds` / 3 each; 0 where the CPU has no AVX2 + FMA (nothing is run then).
double FmaPeakGflops(double seconds);

}  // namespace mixture::kernels
