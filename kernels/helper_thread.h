// One persistent helper thread for work split in two halves at sub-millisecond granularity
// (a PPO minibatch at the easy sizes takes well under a millisecond per half, too little for a
// thread pool that sleeps between tasks). The caller posts a task, does its own half, then
// waits. The helper spins briefly after each task before it sleeps on a condition variable, so
// back-to-back minibatches never pay a wake-up. When the helper cannot run (another process
// holds the other core), the caller does not wait for it: Wait runs a task the helper has not
// started yet on the calling thread (whoever claims it first runs it), blocks instead of
// spinning while the helper runs one, and the helper stops spinning after a task it lost, so
// two update threads on one free core cost about what one thread costs.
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
  // Returns when the posted task has finished (running it here if the helper has not started
  // it); rethrows what it threw.
  void Wait();
  // Tasks the caller ran itself because the helper had not started them (for benchmarks).
  uint64_t tasks_taken_back() const { return taken_back_.load(std::memory_order_relaxed); }

 private:
  void Loop();
  // Runs task_ here, keeping what it threw for Wait, and marks task `n` done.
  void RunTask(uint64_t n);

  // Guards no field of its own: posted_ and stop_ are atomics, but Post and the destructor
  // change them under mu_ so that the helper cannot miss the notify between checking them and
  // sleeping on cv_.
  std::mutex mu_;
  // The helper sleeps on it (with mu_) until posted_ != the count it last ran, or stop_; Post
  // and the destructor notify it.
  std::condition_variable cv_;
  std::atomic<uint64_t> posted_{0}, done_{0};
  // The last task number claimed, by the helper or by Wait (compare-exchange from n - 1 to n):
  // exactly one of them runs task n.
  std::atomic<uint64_t> claimed_{0};
  std::atomic<uint64_t> taken_back_{0};
  // Guards nothing of its own: the helper notifies done_cv_ under it, and a Wait that blocks
  // checks done_ under it, so that the notify cannot fall between the check and the sleep.
  std::mutex done_mu_;
  // Wait sleeps on it (with done_mu_) until done_ reaches its task, when the task outlasts the
  // short spin; the helper notifies it when waiter_ says someone sleeps.
  std::condition_variable done_cv_;
  std::atomic<bool> waiter_{false};
  std::atomic<bool> stop_{false};
  // No lock: handed over by posted_ (Post's release, the helper's acquire) and to whichever
  // thread wins claimed_; back by done_ (release, Wait's acquire); never used by both at once.
  std::function<void()> task_;
  std::exception_ptr error_;
  std::thread thread_;  // last: starts after the members it reads
};

// Chooses, by measurement, whether a split task runs on the helpers or wholly on the caller
// (the same parts in the same buffers, so the results are the same bit for bit): with another
// process on the other core, two update threads on one core are slower than one. Each call
// site asks Split(), times the call and hands the time to Record(); the preferred mode is the
// one with the lower moving average, and the other is re-measured every so often (more rarely
// the worse it was: every 16 calls near parity, up to every 256), so a change of load is
// noticed within a few hundred calls. Not thread-safe (the caller's thread).
class SplitTimer {
 public:
  // Whether the next call should use the helpers.
  bool Split();
  // The duration of the call Split() was last asked for.
  void Record(double seconds);
  // The mode a call site without timing of its own should use now.
  bool PrefersSplit() const { return prefer_split_; }
  // Calls run on the caller alone so far (for benchmarks).
  uint64_t unsplit_calls() const { return unsplit_calls_; }

 private:
  double average_[2] = {0, 0};  // [0] caller alone, [1] split
  int samples_[2] = {0, 0};
  bool prefer_split_ = true;
  bool last_split_ = true;
  uint64_t calls_ = 0, unsplit_calls_ = 0;
};

}  // namespace mixture::kernels
