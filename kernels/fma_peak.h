// The core's single-precision multiply-add peak, measured: twelve independent chains of AVX2
// fused multiply-adds (two 256-bit FMA units of four cycles' latency need at least eight in
// flight), so a product's GFLOP/s can be read against what this core can do at all; and the same
// with 512-bit FMAs where the CPU has AVX-512 (on a core with full-width 512-bit FMA units, such
// as AMD's Zen 5 or Intel's server cores, twice the AVX2 figure; on Zen 4 about the same).
#pragma once

namespace mixture::kernels {

// GFLOP/s of one thread (8 lanes x 2 flops per FMA), the best of three rounds of about
// `seconds` / 3 each; 0 where the CPU has no AVX2 + FMA (nothing is run then).
double FmaPeakGflops(double seconds);

// The same with twelve chains of AVX-512F FMAs (16 lanes); 0 where the CPU has no AVX-512F.
double FmaPeak512Gflops(double seconds);

}  // namespace mixture::kernels
