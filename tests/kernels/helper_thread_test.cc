// The helper thread the fused passes split their work over (kernels/helper_thread.h).
#include <gtest/gtest.h>

#include <chrono>
#include <cstdint>
#include <stdexcept>
#include <thread>
#include <vector>

#include <sched.h>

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

// With the caller and the helper pinned to one CPU (as when another process holds the other
// core), the caller runs tasks the helper has not started instead of waiting for it to be
// scheduled; every task still runs exactly once, on one of the two threads.
TEST(HelperThreadTest, CallerTakesBackTasksTheHelperCannotStart) {
  cpu_set_t old_set;
  ASSERT_EQ(sched_getaffinity(0, sizeof(old_set), &old_set), 0);
  cpu_set_t one;
  CPU_ZERO(&one);
  for (int c = 0; c < CPU_SETSIZE; ++c) {
    if (CPU_ISSET(c, &old_set)) {
      CPU_SET(c, &one);
      break;
    }
  }
  ASSERT_EQ(sched_setaffinity(0, sizeof(one), &one), 0);  // the helper inherits it
  {
    HelperThread helper;
    const int n = 4000;
    std::vector<int> runs(n, 0);
    for (int i = 0; i < n; ++i) {
      helper.Post([&runs, i] {
        volatile int64_t work = 0;
        for (int j = 0; j < 2000; ++j) work = work + j;
        ++runs[i];
      });
      volatile int64_t mine = 0;  // the caller's own half, shorter than the helper's
      for (int j = 0; j < 500; ++j) mine = mine + j;
      helper.Wait();
    }
    for (int i = 0; i < n; ++i) ASSERT_EQ(runs[i], 1) << "task " << i;
    std::printf("tasks taken back by the caller on one CPU: %llu of %d\n",
                static_cast<unsigned long long>(helper.tasks_taken_back()), n);
    EXPECT_GT(helper.tasks_taken_back(), 0u) << "every task waited for a helper sharing the caller's CPU";
  }
  ASSERT_EQ(sched_setaffinity(0, sizeof(old_set), &old_set), 0);
}

// The split / caller-alone choice follows the measured times: with splitting twice as fast it
// splits all but a few probes; when the load changes so that the caller alone is faster, it
// switches within a few hundred calls and stays.
TEST(SplitTimerTest, FollowsTheFasterModeAndNoticesAChange) {
  SplitTimer timer;
  double split_cost = 1.0, alone_cost = 2.0;
  auto run = [&](int calls) {
    int split = 0;
    for (int i = 0; i < calls; ++i) {
      const bool s = timer.Split();
      split += s ? 1 : 0;
      timer.Record(s ? split_cost : alone_cost);
    }
    return split;
  };
  run(50);
  EXPECT_TRUE(timer.PrefersSplit());
  const int split = run(1000);
  EXPECT_GT(split, 980) << "probes of the slower mode should be rare when it is 2x slower";
  EXPECT_LT(split, 1000) << "the slower mode is never re-measured";
  split_cost = 3.0;  // another process took the helper's core
  run(400);
  EXPECT_FALSE(timer.PrefersSplit());
  EXPECT_LT(run(1000), 40) << "still splitting most calls after the change";
}

}  // namespace
}  // namespace mixture::kernels
