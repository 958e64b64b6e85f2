// WorkerPool: every task index runs exactly once per batch whatever the thread count, errors come back to the
// caller (the lowest index's), and the pool keeps working after one.

#include <doctest/doctest.h>

#include <atomic>
#include <stdexcept>
#include <vector>

#include "koop/envs/env.hpp"
#include "koop/envs/worker_pool.hpp"

using namespace koop::envs;

TEST_CASE("each index once per batch, for many batches of every size") {
  for (int workers : {1, 2, 3}) {
    CAPTURE(workers);
    WorkerPool pool(workers);
    std::vector<std::atomic<int>> hits(64);
    for (int batch = 0; batch < 2000; ++batch) {
      const int count = batch % 65;
      auto task = [&](int i) { hits[static_cast<std::size_t>(i)].fetch_add(1, std::memory_order_relaxed); };
      pool.for_each(count, task);
      for (int i = 0; i < 64; ++i) {
        REQUIRE(hits[static_cast<std::size_t>(i)].load() == (i < count ? 1 : 0));
        hits[static_cast<std::size_t>(i)].store(0);
      }
    }
  }
}

TEST_CASE("the lowest failing index's exception reaches the caller; the pool goes on") {
  WorkerPool pool(2);
  std::atomic<int> ran{0};
  auto failing = [&](int i) {
    ran.fetch_add(1);
    if (i == 3 || i == 7) throw std::runtime_error("task " + std::to_string(i));
  };
  for (int round = 0; round < 50; ++round) {
    ran.store(0);
    CHECK_THROWS_WITH(pool.for_each(10, failing), "task 3");
    CHECK(ran.load() == 10);  // the other tasks still ran
  }
  std::atomic<int> sum{0};
  auto fine = [&](int i) { sum.fetch_add(i); };
  pool.for_each(5, fine);
  CHECK(sum.load() == 10);
  CHECK_THROWS_AS(pool.for_each(70000, fine), EnvError);  // more than a batch word can count
}
