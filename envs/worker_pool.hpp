#pragma once
// A fixed set of worker threads for VecEnv: started once, woken per batch, never created or allocating per step.
// The calling thread is worker 0 and takes part, so a pool of 1 has no threads at all.

#include <atomic>
#include <cstdint>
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

  /// Runs task(i) once for every i in [0, count) (count < 65536) and returns when all are done. Worker w owns the
  /// w-th contiguous block of indices, so an env is stepped by the same thread batch after batch and its state
  /// stays in that core's cache; each worker claims its own block's indices one at a time, then takes what is left
  /// of the others'. A helper the scheduler has not run yet is never waited for: the caller takes its block (under
  /// load the kernel often runs a woken helper on the caller's own core, after it). An exception from a task is
  /// rethrown here (the lowest index's).
  template <class Task>
  void for_each(int count, Task& task) {
    run_erased(count, &task, [](void* t, int i) { (*static_cast<Task*>(t))(i); });
  }

 private:
  using Trampoline = void (*)(void*, int);
  void run_erased(int count, void* task, Trampoline call);
  void worker_loop(int index);
  void work(int worker, std::uint64_t epoch);
  bool claim_from(int block, std::uint64_t epoch, int& index, int& count);

  std::vector<std::thread> threads_;
  std::vector<std::exception_ptr> errors_;  // one slot per worker, sized once
  std::vector<int> error_index_;            // the task index of each worker's error
  void* task_ = nullptr;                    // the current batch's task (valid while it has unfinished indices)
  Trampoline call_ = nullptr;
  std::uint32_t epoch_ = 0;                 // batches started (mod 2^32), the caller's own count
  // Each worker's block of the current batch in one word, so that a claim is a single compare-and-swap: epoch (high
  // 32 bits), end of the block (next 16), next unclaimed index (low 16). A helper still holding an older epoch can
  // claim nothing. One cache line per block, so claims in different blocks do not contend.
  struct alignas(64) Block {
    std::atomic<std::uint64_t> word{0};
  };
  std::vector<Block> blocks_;
  int count_ = 0;                           // the current batch's size
  std::atomic<int> done_{0};                // finished tasks of the current batch
  std::atomic<int> generation_{0};          // bumped to wake the helpers
  std::atomic<bool> stop_{false};
  int caller_spin_ = 2000;                  // the caller's adaptive spin length (see worker_pool.cpp)
};

}  // namespace koop::envs
