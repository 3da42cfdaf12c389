// The helper thread the fused passes split their work over (kernels/helper_thread.h).
#include <gtest/gtest.h>

#include <chrono>
#include <cstdint>
#include <stdexcept>
#include <thread>

#include "kernels/helper_thread.h"

namespace mixture::kernels {
namespace {

// Back-to-back tasks (spinning helper) and tasks after it fell asleep all run, once each, and
// an exception thrown on the helper comes back from Wait.
TEST(HelperThreadTest, RunsEveryTaskAndRethrows) {
  HelperThread helper;
  int64_t sum = 0;
  for (int i = 1; i <= 2000; ++i) {
    helper.Post([&sum, i] { sum += i; });
    helper.Wait();
  }
  EXPECT_EQ(sum, 2000 * 2001 / 2);
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  helper.Post([&sum] { sum = -1; });
  helper.Wait();
  EXPECT_EQ(sum, -1);
  helper.Post([] { throw std::runtime_error("boom"); });
  EXPECT_THROW(helper.Wait(), std::runtime_error);
  helper.Post([&sum] { sum = 7; });
  helper.Wait();
  EXPECT_EQ(sum, 7);
}

}  // namespace
}  // namespace mixture::kernels
