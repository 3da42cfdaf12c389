// The learner's thread settings (learner/threads.h): which BLAS threads the in-process rollout
// gets, and that the scoped change of OpenBLAS's pool is undone.
#include <cblas.h>

#include <algorithm>
#include <thread>

#include <gtest/gtest.h>

#include "core/trainer_config.h"
#include "learner/threads.h"
#include "model/compute_threads.h"

namespace mixture::learner {
namespace {

core::TrainerConfig Hard() { return *core::ReferenceTrainerConfig("pp_hard", core::Method::kMixture); }

TEST(Threads, TheRolloutGetsTheUpdatesThreadsOnlyWhenNoBlasThreadsAreGiven) {
  const int cores = std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  core::TrainerConfig c = Hard();
  ASSERT_GE(c.model.hidden, 128);
  ASSERT_EQ(c.update_threads, 2);
  EXPECT_EQ(DefaultBlasThreads(c), 1);  // the update splits its minibatches itself
  EXPECT_EQ(RolloutBlasThreads(c, 0), std::min(2, cores));
  EXPECT_EQ(RolloutBlasThreads(c, 1), 0) << "--blas-threads given: the process's setting stays";
  c.update_threads = 1;
  EXPECT_EQ(RolloutBlasThreads(c, 0), 0);
  core::TrainerConfig easy = *core::ReferenceTrainerConfig("pp_easy", core::Method::kMixture);
  ASSERT_LT(easy.model.hidden, 128);
  EXPECT_EQ(RolloutBlasThreads(easy, 0), 0);
}

TEST(Threads, AScopedBlasThreadCountIsUndone) {
  model::SetComputeThreads(1, 1);
  ASSERT_EQ(openblas_get_num_threads(), 1);
  {
    const model::ScopedBlasThreads two(2);
    EXPECT_EQ(openblas_get_num_threads(), 2);
  }
  EXPECT_EQ(openblas_get_num_threads(), 1);
  {
    const model::ScopedBlasThreads none(0);
    EXPECT_EQ(openblas_get_num_threads(), 1);
  }
  EXPECT_EQ(openblas_get_num_threads(), 1);
}

}  // namespace
}  // namespace mixture::learner
