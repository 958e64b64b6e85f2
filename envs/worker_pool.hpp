#pragma once
// A fixed set of worker threads for VecEnv: started once, woken per batch, never created or allocating per step.
// The calling thread is worker 0 and does its share, so a pool of 1 has no threads at all.

#include <atomic>
#include <exception>
#include <thread>
#include <vector>

namespace koop::envs {

class WorkerPool {
 public:
  /// A pool of `workers` (≥ 1) including the caller.
  explicit WorkerPool(int workers);
  ~WorkerPool();
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  /// Workers including the caller.
  int size() const { return static_cast<int>(threads_.size()) + 1; }

  /// Runs job(w) for every worker w in [0, size()) in parallel, the caller doing w = 0; returns when all are done.
  /// An exception thrown by any worker is rethrown here (the first by worker index).
  template <class Job>
  void run(Job& job) {
    run_erased(&job, [](void* j, int w) { (*static_cast<Job*>(j))(w); });
  }

 private:
  using Trampoline = void (*)(void*, int);
  void run_erased(void* job, Trampoline call);
  void worker_loop(int index);
  void call_job(int index);

  std::vector<std::thread> threads_;
  std::vector<std::exception_ptr> errors_;  // one slot per worker, sized once
  void* job_ = nullptr;
  Trampoline call_ = nullptr;
  std::atomic<int> generation_{0};  // bumped to start a batch
  std::atomic<int> pending_{0};     // helper workers still busy with the batch
  std::atomic<bool> stop_{false};
  int caller_spin_ = 2000;  // the caller's adaptive spin length (see worker_pool.cpp)
};

}  // namespace koop::envs
