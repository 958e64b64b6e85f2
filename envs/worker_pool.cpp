#include "koop/envs/worker_pool.hpp"

#include <algorithm>

#include "koop/envs/env.hpp"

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

constexpr std::uint64_t kIndexMask = 0xffff;

std::uint64_t epoch_of(std::uint64_t b) { return b >> 32; }
int end_of(std::uint64_t b) { return static_cast<int>((b >> 16) & kIndexMask); }
int next_of(std::uint64_t b) { return static_cast<int>(b & kIndexMask); }

}  // namespace

WorkerPool::WorkerPool(int workers) {
  if (workers < 1) throw EnvError("WorkerPool: need at least one worker, got " + std::to_string(workers));
  errors_.resize(static_cast<std::size_t>(workers));
  blocks_ = std::vector<Block>(static_cast<std::size_t>(workers));
  error_index_.resize(static_cast<std::size_t>(workers));
  threads_.reserve(static_cast<std::size_t>(workers - 1));
  for (int w = 1; w < workers; ++w) threads_.emplace_back([this, w] { worker_loop(w); });
}

WorkerPool::~WorkerPool() {
  stop_.store(true, std::memory_order_release);
  generation_.fetch_add(1, std::memory_order_acq_rel);
  generation_.notify_all();
  for (std::thread& t : threads_) t.join();
}

bool WorkerPool::claim_from(int block, std::uint64_t epoch, int& index, int& count) {
  std::atomic<std::uint64_t>& word = blocks_[static_cast<std::size_t>(block)].word;
  std::uint64_t b = word.load(std::memory_order_acquire);
  for (;;) {
    if (epoch_of(b) != epoch || next_of(b) >= end_of(b)) return false;
    if (word.compare_exchange_weak(b, b + 1, std::memory_order_acq_rel, std::memory_order_acquire)) break;
  }
  // Index next_of(b) is ours. The batch cannot end before it is done, so task_, call_ and count_ are its own.
  index = next_of(b);
  count = count_;
  return true;
}

void WorkerPool::work(int worker, std::uint64_t epoch) {
  const int workers = size();
  // The worker's own block first, then the others' leftovers in turn.
  for (int k = 0; k < workers; ++k) {
    const int block = (worker + k) % workers;
    int index = 0, count = 0;
    while (claim_from(block, epoch, index, count)) {
      try {
        call_(task_, index);
      } catch (...) {
        const auto w = static_cast<std::size_t>(worker);
        if (!errors_[w] || index < error_index_[w]) {
          errors_[w] = std::current_exception();
          error_index_[w] = index;
        }
      }
      if (done_.fetch_add(1, std::memory_order_acq_rel) + 1 == count) done_.notify_one();
    }
  }
}

void WorkerPool::run_erased(int count, void* task, Trampoline call) {
  if (count < 0 || static_cast<std::uint64_t>(count) > kIndexMask)
    throw EnvError("WorkerPool: batch of " + std::to_string(count) + " tasks, at most 65535");
  if (count == 0) return;
  task_ = task;
  call_ = call;
  count_ = count;
  for (auto& e : errors_) e = nullptr;
  done_.store(0, std::memory_order_relaxed);
  ++epoch_;
  // Publishes task_, call_, count_ and done_ = 0 to every helper that reads this epoch in a block. A helper that
  // sees some blocks published and not yet the rest simply claims from those; the caller scans every block after
  // publishing them all, so no index is left behind.
  const int workers = size();
  for (int w = 0; w < workers; ++w) {
    const auto begin = static_cast<std::uint64_t>(count * w / workers), end = static_cast<std::uint64_t>(count * (w + 1) / workers);
    blocks_[static_cast<std::size_t>(w)].word.store((static_cast<std::uint64_t>(epoch_) << 32) | (end << 16) | begin,
                                                    std::memory_order_release);
  }
  if (!threads_.empty()) {
    generation_.fetch_add(1, std::memory_order_acq_rel);
    generation_.notify_all();
  }
  work(0, epoch_);
  // Only indices a helper has claimed can still be running.
  spin_then_wait(done_, [count](int d) { return d == count; }, caller_spin_);
  std::exception_ptr first;
  int first_index = count;
  for (std::size_t w = 0; w < errors_.size(); ++w)
    if (errors_[w] && error_index_[w] < first_index) {
      first = errors_[w];
      first_index = error_index_[w];
    }
  if (first) std::rethrow_exception(first);
}

void WorkerPool::worker_loop(int index) {
  int seen = 0;
  int spin = kMaxSpin;
  for (;;) {
    spin_then_wait(generation_, [seen](int g) { return g != seen; }, spin);
    seen = generation_.load(std::memory_order_acquire);
    if (stop_.load(std::memory_order_acquire)) return;
    work(index, epoch_of(blocks_[static_cast<std::size_t>(index)].word.load(std::memory_order_acquire)));
  }
}

}  // namespace koop::envs
