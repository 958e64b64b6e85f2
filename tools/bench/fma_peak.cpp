#include "tools/bench/fma_peak.hpp"

#include <benchmark/benchmark.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <thread>
#include <vector>

#include "koop/core/simd.hpp"
#include "tools/bench/harness.hpp"

namespace koop::bench {

namespace {

// Independent accumulators per thread: a multiply-add has a latency of about 4 cycles and two issue each cycle,
// so at least 8 chains keep both units busy; 16 leave room and still fit in the 32 vector registers.
constexpr int kChains = 16;

#if KOOP_HAVE_VECTOR_TYPES
using Lane = simd::Vec<float>;
constexpr int kLanes = simd::kLanes<float>;
float lane_sum(const Lane& v) { return simd::sum<float>(v); }
#else
using Lane = float;
constexpr int kLanes = 1;
float lane_sum(float v) { return v; }
#endif

/// `reps` rounds of acc = acc * x + y on every chain. x < 1 keeps the values bounded (they tend to y / (1 - x));
/// x and y come through a volatile, so the compiler can neither fold nor shorten the chains.
float chains(std::int64_t reps) {
  static volatile float x_source = 0.999999f, y_source = 1e-6f;
  const Lane x = Lane{} + x_source, y = Lane{} + y_source;
  Lane acc[kChains];
  for (int i = 0; i < kChains; ++i) acc[i] = Lane{} + 0.01f * static_cast<float>(i);
  for (std::int64_t r = 0; r < reps; ++r)
    for (int i = 0; i < kChains; ++i) acc[i] = acc[i] * x + y;
  Lane total{};
  for (int i = 0; i < kChains; ++i) total += acc[i];
  return lane_sum(total);
}

/// Seconds that `threads` threads take for `reps` rounds each, started together.
double timed_rounds(int threads, std::int64_t reps) {
  std::atomic<int> ready{0};
  std::atomic<bool> go{false};
  std::vector<float> sink(static_cast<std::size_t>(threads));
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t)
    pool.emplace_back([&, t] {
      ready.fetch_add(1);
      while (!go.load()) std::this_thread::yield();
      sink[static_cast<std::size_t>(t)] = chains(reps);
    });
  while (ready.load() < threads - 1) std::this_thread::yield();
  const auto t0 = std::chrono::steady_clock::now();
  go.store(true);
  sink[0] = chains(reps);
  for (std::thread& th : pool) th.join();
  const double s = seconds_since(t0);
  for (float v : sink) benchmark::DoNotOptimize(v);
  return s;
}

}  // namespace

FmaPeak fma_peak(int threads, double seconds) {
  std::int64_t reps = 1 << 16;
  double s = timed_rounds(threads, reps);
  while (s < 0.05) s = timed_rounds(threads, reps *= 4);  // long enough to time, and the clocks up to speed
  reps = static_cast<std::int64_t>(static_cast<double>(reps) * seconds / s) + 1;
  // The best of three: the peak is what the cores can do, and a neighbour's load only takes from it.
  double best = 1e300;
  for (int i = 0; i < 3; ++i) best = std::min(best, timed_rounds(threads, reps));
  const double multiply_adds = static_cast<double>(threads) * static_cast<double>(reps) * kChains * kLanes;
  return {threads, kLanes, 2 * multiply_adds / best / 1e9};
}

std::string vector_isa_name() {
#if KOOP_SIMD_BYTES == 64
  return "AVX-512";
#elif KOOP_SIMD_BYTES == 32
  return "AVX";
#else
  return "SSE";
#endif
}

}  // namespace koop::bench
