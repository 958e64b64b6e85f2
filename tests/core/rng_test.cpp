#include "koop/core/rng.hpp"

#include <doctest/doctest.h>

#include <cmath>
#include <cstdint>

using namespace koop;

// The streams are part of what koop promises: a seed gives the same parameters, minibatches and episodes on every
// machine, and checkpoints store the generator's state. These values are the stream's; a change to them is a
// change to every result koop has published.
TEST_CASE("a seed fixes the stream, the same on every platform") {
  Rng r(42);
  CHECK(r.next() == 1546998764402558742ull);
  CHECK(r.next() == 6990951692964543102ull);
  CHECK(r.next() == 12544586762248559009ull);
  CHECK(mix64(1) == 6238072747940578789ull);
  Rng u(7);
  CHECK(u.uniform() == 0.7005764821796896);  // exact: 53 bits of the stream
  CHECK(u.normal() == doctest::Approx(0.85330230797749407).epsilon(1e-14));  // through the C library's log and cos
  Rng b(3);
  CHECK(b.below(10) == 6);
  CHECK(b.below(1000000007) == 640581011);
}

TEST_CASE("a generator restored from its state goes on exactly where it was, its cached normal included") {
  Rng a(11);
  a.normal();  // leaves the second Box-Muller value cached
  Rng b(99);
  b.set_state(a.state());
  for (int i = 0; i < 5; ++i) CHECK(a.normal() == b.normal());
  CHECK(a.next() == b.next());
  Rng c(11), d(11);
  c.reseed(5);
  d.reseed(5);
  CHECK(c.next() == d.next());
}

TEST_CASE("uniform, below and normal have their distributions") {
  Rng r(1);
  const int n = 200000;
  double sum = 0, normal_sum = 0, normal_sq = 0;
  bool in_range = true;
  for (int i = 0; i < n; ++i) {
    const double u = r.uniform();
    in_range = in_range && u >= 0 && u < 1 && r.below(7) < 7;
    sum += u;
    const double z = r.normal();
    normal_sum += z;
    normal_sq += z * z;
  }
  CHECK(in_range);
  CHECK(sum / n == doctest::Approx(0.5).epsilon(0.01));
  CHECK(std::abs(normal_sum / n) < 0.01);
  CHECK(normal_sq / n == doctest::Approx(1.0).epsilon(0.02));
  const double lo = 2, hi = 5, v = r.uniform(lo, hi);
  CHECK((v >= lo && v < hi));
}
