// One persistent helper thread for work split in two halves at sub-millisecond granularity
// (a PPO minibatch at the easy sizes takes well under a millisecond per half, too little for a
// thread pool that sleeps between tasks). The caller posts a task, does its own half, then
// waits; the helper spins briefly after each task before it sleeps on a condition variable,
// so back-to-back minibatches never pay a wake-up.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>

namespace mixture::kernels {

class HelperThread {
 public:
  HelperThread();
  ~HelperThread();
  HelperThread(const HelperThread&) = delete;
  HelperThread& operator=(const HelperThread&) = delete;

  // Runs `task` on the helper. At most one task is in flight: call Wait before the next Post.
  void Post(std::function<void()> task);
  // Returns when the posted task has finished; rethrows what it threw.
  void Wait();

 private:
  void Loop();

  // Guards no field of its own: posted_ and stop_ are atomics, but Post and the destructor
  // change them under mu_ so that the helper cannot miss the notify between checking them and
  // sleeping on cv_.
  std::mutex mu_;
  // The helper sleeps on it (with mu_) until posted_ != the count it last ran, or stop_; Post
  // and the destructor notify it.
  std::condition_variable cv_;
  std::atomic<uint64_t> posted_{0}, done_{0};
  std::atomic<bool> stop_{false};
  // No lock: handed over by posted_ (Post's release, the helper's acquire) and back by done_
  // (the helper's release, Wait's acquire); never touched by both threads at once.
  std::function<void()> task_;
  std::exception_ptr error_;
  std::thread thread_;  // last: starts after the members it reads
};

}  // namespace mixture::kernels
