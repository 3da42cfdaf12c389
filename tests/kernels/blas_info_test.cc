// The OpenBLAS kernel name that benchmarks and summaries record, and the AVX-512 FMA peak.
#include "kernels/blas_info.h"

#include <gtest/gtest.h>
#include <strings.h>

#include <cstdlib>

#include "kernels/fma_peak.h"

namespace mixture::kernels {
namespace {

// OpenBLAS names the kernel set it loaded; with OPENBLAS_CORETYPE set (these machines set it,
// CI keeps it) the name is that one, so the record says which kernels ran.
TEST(BlasInfo, NamesTheKernelsOpenBlasLoaded) {
  const std::string name = BlasCoreName();
  EXPECT_NE(name, "unknown");
  EXPECT_FALSE(name.empty());
  EXPECT_NE(name.back(), ' ');
  const char* forced = std::getenv("OPENBLAS_CORETYPE");
  if (forced != nullptr && *forced != '\0') {
    EXPECT_EQ(strcasecmp(name.c_str(), forced), 0) << name << " against OPENBLAS_CORETYPE=" << forced;
  }
}

// The 512-bit chains run exactly where the CPU has AVX-512F, and measure something there.
TEST(FmaPeak, Avx512PeakWhereTheCpuHasIt) {
  const double peak512 = FmaPeak512Gflops(0.03);
#if defined(__x86_64__) && defined(__GNUC__)
  if (__builtin_cpu_supports("avx512f")) {
    EXPECT_GT(peak512, 1.0);
    return;
  }
#endif
  EXPECT_EQ(peak512, 0.0);
}

}  // namespace
}  // namespace mixture::kernels
