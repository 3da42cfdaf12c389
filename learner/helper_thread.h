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

namespace mixture::learner {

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

  std::mutex mu_;
  std::condition_variable cv_;
  std::atomic<uint64_t> posted_{0}, done_{0};
  std::atomic<bool> stop_{false};
  std::function<void()> task_;
  std::exception_ptr error_;
  std::thread thread_;  // last: starts after the members it reads
};

}  // namespace mixture::learner
