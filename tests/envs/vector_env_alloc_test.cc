// "A step allocates nothing": counts heap allocations made while a VectorEnv steps (with
// auto-resets, and with the comm wrapper) on every preset.
#include <atomic>
#include <cstdlib>
#include <new>
#include <vector>

#include <gtest/gtest.h>

#include "common/rng.h"
#include "core/env_spec.h"
#include "envs/vector_env.h"

// The replacement operator new below pairs malloc with free on purpose.
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"

namespace {
std::atomic<long> g_allocations{0};
}  // namespace

void* operator new(size_t size) {
  ++g_allocations;
  if (void* p = std::malloc(size ? size : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, size_t) noexcept { std::free(p); }

namespace mixture::envs {
namespace {

class NoAllocation : public testing::TestWithParam<std::string> {};

TEST_P(NoAllocation, StepAndAutoResetAllocateNothing) {
  auto spec = *core::MakeEnvSpec(GetParam());
  for (int comm : {0, core::kCommSize}) {
    VectorEnv venv(spec, 8, 3, comm);
    const int n = spec->num_agents();
    std::vector<int32_t> actions(8 * n), messages(8 * n);
    Rng rng(5);
    int resets = 0;
    const long before = g_allocations.load();
    for (int step = 0; step < 2000; ++step) {
      for (int k = 0; k < 8 * n; ++k) {
        actions[k] = static_cast<int32_t>(rng.UniformInt(spec->num_actions(k % n)));
        messages[k] = static_cast<int32_t>(rng.UniformInt(core::kCommSize));
      }
      venv.Step(actions.data(), comm ? messages.data() : nullptr);
      for (int e = 0; e < 8; ++e) resets += venv.dones()[e];
    }
    EXPECT_EQ(g_allocations.load(), before) << "comm " << comm;
    EXPECT_GT(resets, 0);
  }
}

INSTANTIATE_TEST_SUITE_P(AllPresets, NoAllocation, testing::ValuesIn(core::PresetNames()),
                         [](const testing::TestParamInfo<std::string>& info) {
                           return info.param;
                         });

}  // namespace
}  // namespace mixture::envs
