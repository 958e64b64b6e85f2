#include "envs/worker_pool.hpp"

#include <algorithm>

#include "envs/env.hpp"

namespace koop::envs {

namespace {

// Waiting for a batch to start or finish: a busy spin first, which catches a partner that is about to be done
// without the futex wake-up latency, then a futex sleep so that an idle pool costs nothing. The spin adapts: it
// doubles after a wait it caught and halves after one it did not. When the cores are shared (other processes, or
// more threads than cores) spins keep failing and shrink, so a waiter soon sleeps and leaves the core to the thread
// it waits for; busy spinning there cost several times the work itself. No sched_yield: it would hand the core to
// another process for a whole time slice.
constexpr int kMaxSpin = 2000;  // pause rounds, about 45 µs on the 2-core EPYC machines
constexpr int kMinSpin = 32;

template <class T, class Pred>
void spin_then_wait(std::atomic<T>& a, Pred done, int& spin) {
  for (int i = 0; i < spin; ++i) {
    if (done(a.load(std::memory_order_acquire))) {
      spin = std::min(kMaxSpin, 2 * spin);
      return;
    }
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();
#endif
  }
  spin = std::max(kMinSpin, spin / 2);
  for (T v = a.load(std::memory_order_acquire); !done(v); v = a.load(std::memory_order_acquire)) a.wait(v);
}

}  // namespace

WorkerPool::WorkerPool(int workers) {
  if (workers < 1) throw EnvError("WorkerPool: need at least one worker, got " + std::to_string(workers));
  errors_.resize(static_cast<std::size_t>(workers));
  threads_.reserve(static_cast<std::size_t>(workers - 1));
  for (int w = 1; w < workers; ++w) threads_.emplace_back([this, w] { worker_loop(w); });
}

WorkerPool::~WorkerPool() {
  stop_.store(true, std::memory_order_release);
  generation_.fetch_add(1, std::memory_order_acq_rel);
  generation_.notify_all();
  for (std::thread& t : threads_) t.join();
}

void WorkerPool::call_job(int index) {
  try {
    call_(job_, index);
  } catch (...) {
    errors_[static_cast<std::size_t>(index)] = std::current_exception();
  }
}

void WorkerPool::run_erased(void* job, Trampoline call) {
  job_ = job;
  call_ = call;
  for (auto& e : errors_) e = nullptr;
  if (!threads_.empty()) {
    pending_.store(static_cast<int>(threads_.size()), std::memory_order_relaxed);
    generation_.fetch_add(1, std::memory_order_acq_rel);  // publishes job_ and call_ to the workers
    generation_.notify_all();
  }
  call_job(0);
  if (!threads_.empty()) spin_then_wait(pending_, [](int p) { return p == 0; }, caller_spin_);
  for (auto& e : errors_)
    if (e) std::rethrow_exception(e);
}

void WorkerPool::worker_loop(int index) {
  int seen = 0;
  int spin = kMaxSpin;
  for (;;) {
    spin_then_wait(generation_, [seen](int g) { return g != seen; }, spin);
    seen = generation_.load(std::memory_order_acquire);
    if (stop_.load(std::memory_order_acquire)) return;
    call_job(index);
    if (pending_.fetch_sub(1, std::memory_order_acq_rel) == 1) pending_.notify_one();
  }
}

}  // namespace koop::envs
