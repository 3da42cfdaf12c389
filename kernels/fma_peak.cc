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
// NAME(rounds): `rounds` x 12 FMAs on 12 registers of type V, for the instruction set TARGET; the
// empty asm keeps every chain live and in a register. A macro because the intrinsics of a wider
// set can only be called from a function built for it.
#define MIXTURE_FMA_CHAINS(NAME, TARGET, V, SET1, FMADD, ADD, FIRST_LANE)                          \
  __attribute__((target(TARGET))) float NAME(long rounds) {                                        \
    V a0 = SET1(1.0f), a1 = a0, a2 = a0, a3 = a0, a4 = a0, a5 = a0;                                \
    V a6 = a0, a7 = a0, a8 = a0, a9 = a0, a10 = a0, a11 = a0;                                      \
    const V x = SET1(0.999999f), y = SET1(1e-7f);                                                  \
    for (long r = 0; r < rounds; ++r) {                                                            \
      a0 = FMADD(a0, x, y), a1 = FMADD(a1, x, y), a2 = FMADD(a2, x, y), a3 = FMADD(a3, x, y);      \
      a4 = FMADD(a4, x, y), a5 = FMADD(a5, x, y), a6 = FMADD(a6, x, y), a7 = FMADD(a7, x, y);      \
      a8 = FMADD(a8, x, y), a9 = FMADD(a9, x, y), a10 = FMADD(a10, x, y), a11 = FMADD(a11, x, y);  \
      asm volatile("" : "+v"(a0), "+v"(a1), "+v"(a2), "+v"(a3), "+v"(a4), "+v"(a5), "+v"(a6),      \
                   "+v"(a7), "+v"(a8), "+v"(a9), "+v"(a10), "+v"(a11));                            \
    }                                                                                              \
    const V s = ADD(ADD(ADD(a0, a1), ADD(a2, a3)), ADD(ADD(a4, a5), ADD(a6, a7)));                 \
    return FIRST_LANE(ADD(s, ADD(ADD(a8, a9), ADD(a10, a11))));                                    \
  }

MIXTURE_FMA_CHAINS(FmaChains, "avx2,fma", __m256, _mm256_set1_ps, _mm256_fmadd_ps, _mm256_add_ps,
                   _mm256_cvtss_f32)
MIXTURE_FMA_CHAINS(FmaChains512, "avx512f", __m512, _mm512_set1_ps, _mm512_fmadd_ps, _mm512_add_ps,
                   _mm512_cvtss_f32)
#undef MIXTURE_FMA_CHAINS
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
