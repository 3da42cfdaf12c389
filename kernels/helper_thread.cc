#include "kernels/helper_thread.h"

#include <chrono>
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

void HelperThread::Wait() {
  const uint64_t want = posted_.load(std::memory_order_relaxed);
  for (uint32_t spins = 0; done_.load(std::memory_order_acquire) != want; ++spins) {
    if (spins < (1u << 16)) {
      MIXTURE_PAUSE();
    } else {
      std::this_thread::yield();
    }
  }
  if (error_) std::rethrow_exception(std::exchange(error_, nullptr));
}

void HelperThread::Loop() {
  uint64_t seen = 0;
  for (;;) {
    const auto until = std::chrono::steady_clock::now() + kSpin;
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
    try {
      task_();
    } catch (...) {
      error_ = std::current_exception();
    }
    done_.store(seen, std::memory_order_release);
  }
}

}  // namespace mixture::kernels
