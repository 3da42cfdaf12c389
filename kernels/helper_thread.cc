#include "kernels/helper_thread.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <utility>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#define MIXTURE_PAUSE() _mm_pause()
#else
#define MIXTURE_PAUSE() std::this_thread::yield()
#endif

namespace mixture::kernels {
namespace {
// How long the helper keeps polling after a task before it sleeps: longer than the optimiser
// step and the gathering between two PPO minibatches, short against a rollout.
constexpr auto kSpin = std::chrono::microseconds(500);
// How long Wait polls for a task the helper runs before it sleeps: a helper on its own core
// finishes its half within this at the easy sizes; one that shares a core gets it sooner.
constexpr auto kWaitSpin = std::chrono::microseconds(200);
}  // namespace

HelperThread::HelperThread() : thread_([this] { Loop(); }) {}

HelperThread::~HelperThread() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stop_.store(true, std::memory_order_release);
  }
  cv_.notify_one();
  thread_.join();
}

void HelperThread::Post(std::function<void()> task) {
  task_ = std::move(task);
  {
    std::lock_guard<std::mutex> lock(mu_);
    posted_.fetch_add(1, std::memory_order_release);
  }
  cv_.notify_one();
}

void HelperThread::RunTask(uint64_t n) {
  try {
    task_();
  } catch (...) {
    error_ = std::current_exception();
  }
  done_.store(n, std::memory_order_seq_cst);
}

void HelperThread::Wait() {
  const uint64_t want = posted_.load(std::memory_order_relaxed);
  uint64_t unclaimed = want - 1;
  if (claimed_.compare_exchange_strong(unclaimed, want, std::memory_order_acq_rel)) {
    RunTask(want);  // the helper has not started it: it is not running, or is busy elsewhere
    taken_back_.fetch_add(1, std::memory_order_relaxed);
  }
  const auto until = std::chrono::steady_clock::now() + kWaitSpin;
  for (uint32_t spins = 0; done_.load(std::memory_order_acquire) != want; ++spins) {
    MIXTURE_PAUSE();
    if ((spins & 255u) == 255u && std::chrono::steady_clock::now() > until) {
      // The helper runs the task but slowly (it shares a core): sleep so that it gets the core.
      std::unique_lock<std::mutex> lock(done_mu_);
      waiter_.store(true, std::memory_order_seq_cst);
      done_cv_.wait(lock, [&] { return done_.load(std::memory_order_seq_cst) == want; });
      waiter_.store(false, std::memory_order_relaxed);
    }
  }
  if (error_) std::rethrow_exception(std::exchange(error_, nullptr));
}

void HelperThread::Loop() {
  uint64_t seen = 0;
  bool lost_last = false;  // the caller took the last task back: spinning does not pay now
  for (;;) {
    const auto until = std::chrono::steady_clock::now() + (lost_last ? std::chrono::microseconds(0) : kSpin);
    uint32_t spins = 0;
    while (posted_.load(std::memory_order_acquire) == seen && !stop_.load(std::memory_order_acquire)) {
      MIXTURE_PAUSE();
      if ((++spins & 255u) == 0 && std::chrono::steady_clock::now() > until) {
        std::unique_lock<std::mutex> lock(mu_);
        cv_.wait(lock, [&] {
          return posted_.load(std::memory_order_acquire) != seen || stop_.load(std::memory_order_acquire);
        });
      }
    }
    if (stop_.load(std::memory_order_acquire)) return;
    seen = posted_.load(std::memory_order_acquire);
    uint64_t unclaimed = seen - 1;
    lost_last = !claimed_.compare_exchange_strong(unclaimed, seen, std::memory_order_acq_rel);
    if (lost_last) continue;  // Wait runs it
    RunTask(seen);
    if (waiter_.load(std::memory_order_seq_cst)) {
      std::lock_guard<std::mutex> lock(done_mu_);
      done_cv_.notify_one();
    }
  }
}

bool SplitTimer::Split() {
  ++calls_;
  constexpr int kWarmup = 4;  // samples of each mode before the averages decide
  if (samples_[0] < kWarmup || samples_[1] < kWarmup) {
    last_split_ = (calls_ % 2) == 0;
  } else {
    const double better = std::min(average_[0], average_[1]), worse = std::max(average_[0], average_[1]);
    const double ratio = better > 0 ? worse / better : 1.0;
    const uint64_t every = static_cast<uint64_t>(std::min(256.0, 16.0 * std::pow(ratio, 4.0)));
    last_split_ = (calls_ % std::max<uint64_t>(every, 16)) == 0 ? !prefer_split_ : prefer_split_;
  }
  if (!last_split_) ++unsplit_calls_;
  return last_split_;
}

void SplitTimer::Record(double seconds) {
  const int m = last_split_ ? 1 : 0;
  average_[m] = samples_[m] == 0 ? seconds : 0.9 * average_[m] + 0.1 * seconds;
  ++samples_[m];
  if (samples_[0] > 0 && samples_[1] > 0) prefer_split_ = average_[1] <= average_[0];
}

}  // namespace mixture::kernels
