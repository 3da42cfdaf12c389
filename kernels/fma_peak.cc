#include "kernels/fma_peak.h"

#include <algorithm>

#include "common/clock.h"

#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#define MIXTURE_FMA_PEAK_X86 1
#endif

namespace mixture::kernels {
namespace {

#ifdef MIXTURE_FMA_PEAK_X86
// `rounds` x 12 FMAs on 12 registers; the empty asm keeps every chain live and in a register.
__attribute__((target("avx2,fma"))) float FmaChains(long rounds) {
  __m256 a0 = _mm256_set1_ps(1.0f), a1 = a0, a2 = a0, a3 = a0, a4 = a0, a5 = a0;
  __m256 a6 = a0, a7 = a0, a8 = a0, a9 = a0, a10 = a0, a11 = a0;
  const __m256 x = _mm256_set1_ps(0.999999f), y = _mm256_set1_ps(1e-7f);
  for (long r = 0; r < rounds; ++r) {
    a0 = _mm256_fmadd_ps(a0, x, y), a1 = _mm256_fmadd_ps(a1, x, y), a2 = _mm256_fmadd_ps(a2, x, y);
    a3 = _mm256_fmadd_ps(a3, x, y), a4 = _mm256_fmadd_ps(a4, x, y), a5 = _mm256_fmadd_ps(a5, x, y);
    a6 = _mm256_fmadd_ps(a6, x, y), a7 = _mm256_fmadd_ps(a7, x, y), a8 = _mm256_fmadd_ps(a8, x, y);
    a9 = _mm256_fmadd_ps(a9, x, y), a10 = _mm256_fmadd_ps(a10, x, y), a11 = _mm256_fmadd_ps(a11, x, y);
    asm volatile("" : "+x"(a0), "+x"(a1), "+x"(a2), "+x"(a3), "+x"(a4), "+x"(a5), "+x"(a6), "+x"(a7),
                 "+x"(a8), "+x"(a9), "+x"(a10), "+x"(a11));
  }
  const __m256 s = _mm256_add_ps(_mm256_add_ps(_mm256_add_ps(a0, a1), _mm256_add_ps(a2, a3)),
                                 _mm256_add_ps(_mm256_add_ps(a4, a5), _mm256_add_ps(a6, a7)));
  const __m256 t = _mm256_add_ps(s, _mm256_add_ps(_mm256_add_ps(a8, a9), _mm256_add_ps(a10, a11)));
  return _mm256_cvtss_f32(t);
}

// The same chains with 512-bit registers.
__attribute__((target("avx512f"))) float FmaChains512(long rounds) {
  __m512 a0 = _mm512_set1_ps(1.0f), a1 = a0, a2 = a0, a3 = a0, a4 = a0, a5 = a0;
  __m512 a6 = a0, a7 = a0, a8 = a0, a9 = a0, a10 = a0, a11 = a0;
  const __m512 x = _mm512_set1_ps(0.999999f), y = _mm512_set1_ps(1e-7f);
  for (long r = 0; r < rounds; ++r) {
    a0 = _mm512_fmadd_ps(a0, x, y), a1 = _mm512_fmadd_ps(a1, x, y), a2 = _mm512_fmadd_ps(a2, x, y);
    a3 = _mm512_fmadd_ps(a3, x, y), a4 = _mm512_fmadd_ps(a4, x, y), a5 = _mm512_fmadd_ps(a5, x, y);
    a6 = _mm512_fmadd_ps(a6, x, y), a7 = _mm512_fmadd_ps(a7, x, y), a8 = _mm512_fmadd_ps(a8, x, y);
    a9 = _mm512_fmadd_ps(a9, x, y), a10 = _mm512_fmadd_ps(a10, x, y), a11 = _mm512_fmadd_ps(a11, x, y);
    asm volatile("" : "+v"(a0), "+v"(a1), "+v"(a2), "+v"(a3), "+v"(a4), "+v"(a5), "+v"(a6), "+v"(a7),
                 "+v"(a8), "+v"(a9), "+v"(a10), "+v"(a11));
  }
  const __m512 s = _mm512_add_ps(_mm512_add_ps(_mm512_add_ps(a0, a1), _mm512_add_ps(a2, a3)),
                                 _mm512_add_ps(_mm512_add_ps(a4, a5), _mm512_add_ps(a6, a7)));
  const __m512 t = _mm512_add_ps(s, _mm512_add_ps(_mm512_add_ps(a8, a9), _mm512_add_ps(a10, a11)));
  return _mm512_reduce_add_ps(t);
}
#endif

// GFLOP/s of `chains(rounds)` (12 FMAs of `lanes` lanes per round), best of three rounds.
template <typename Chains>
double BestRate(double seconds, int lanes, Chains chains) {
  constexpr long kRounds = 1 << 20;  // 12.6 M FMAs, a few milliseconds
  const double flops_per_round = 12.0 * lanes * 2;
  double best = 0.0;
  volatile float sink = 0.0f;
  for (int round = 0; round < 3; ++round) {
    long done = 0;
    const auto start = SteadyClock::now();
    double elapsed = 0.0;
    do {
      sink = sink + chains(kRounds);
      done += kRounds;
      elapsed = SecondsSince(start);
    } while (elapsed < seconds / 3);
    best = std::max(best, done * flops_per_round / elapsed / 1e9);
  }
  return best;
}

}  // namespace

double FmaPeakGflops(double seconds) {
#ifdef MIXTURE_FMA_PEAK_X86
  if (!__builtin_cpu_supports("avx2") || !__builtin_cpu_supports("fma")) return 0.0;
  return BestRate(seconds, 8, FmaChains);
#else
  (void)seconds;
  return 0.0;
#endif
}

double FmaPeak512Gflops(double seconds) {
#ifdef MIXTURE_FMA_PEAK_X86
  if (!__builtin_cpu_supports("avx512f")) return 0.0;
  return BestRate(seconds, 16, FmaChains512);
#else
  (void)seconds;
  return 0.0;
#endif
}

}  // namespace mixture::kernels
