// BipedalWalker's terrain generator on its own.

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>

#include "koop/envs/walker_constants.hpp"
#include "koop/envs/walker_terrain.hpp"

using namespace koop::envs;
using namespace koop::envs::walker;

namespace {

Terrain make(bool hardcore, std::uint64_t seed) {
  EnvRng rng(seed);
  Terrain t;
  generate_terrain(hardcore, rng, t);
  return t;
}

double width(const std::array<Point, 4>& q) { return q[1].x - q[0].x; }
double height(const std::array<Point, 4>& q) { return q[2].y - q[1].y; }

}  // namespace

TEST_CASE("normal terrain: 200 evenly spaced vertices, a flat start pad, grass only, near the nominal height") {
  for (std::uint64_t seed = 0; seed < 20; ++seed) {
    CAPTURE(seed);
    const Terrain t = make(false, seed);
    REQUIRE(t.x.size() == 200);
    REQUIRE(t.y.size() == 200);
    CHECK(t.obstacles.empty());
    for (int i = 0; i < 200; ++i) CHECK(t.x[i] == doctest::Approx(i * kTerrainStep));
    for (int i = 0; i <= kTerrainStartPad; ++i) CHECK(t.y[i] == kTerrainHeight);
    const auto [lo, hi] = std::minmax_element(t.y.begin(), t.y.end());
    CHECK(*lo > kTerrainHeight - 2.5);
    CHECK(*hi < kTerrainHeight + 2.5);
    CHECK(*hi - *lo > 0.05);  // the grass is not flat after the pad
  }
}

TEST_CASE("the same seed gives the same track; another seed another") {
  CHECK(make(true, 5).y == make(true, 5).y);
  CHECK(make(true, 5).obstacles.size() == make(true, 5).obstacles.size());
  CHECK(make(false, 5).y != make(false, 6).y);
}

TEST_CASE("hardcore terrain: pit walls, stumps and stairs of the documented sizes") {
  int pits = 0, stumps = 0, stairs = 0;
  for (std::uint64_t seed = 0; seed < 30; ++seed) {
    CAPTURE(seed);
    const Terrain t = make(true, seed);
    REQUIRE(t.x.size() == 200);
    for (int i = 0; i <= kTerrainStartPad; ++i) CHECK(t.y[i] == kTerrainHeight);
    CHECK(!t.obstacles.empty());
    for (const auto& q : t.obstacles) {
      const double w = width(q) / kTerrainStep, h = height(q) / kTerrainStep;
      CHECK(q[0].x > kTerrainStartPad * kTerrainStep - 1e-9);
      if (std::abs(w - 1) < 1e-9 && std::abs(h - 4) < 1e-9) {
        ++pits;
      } else if (std::abs(w - h) < 1e-9 && (std::abs(w - 1) < 1e-9 || std::abs(w - 2) < 1e-9)) {
        ++stumps;
      } else if (std::abs(w - 4) < 1e-9 && std::abs(h - 1) < 1e-9) {
        ++stairs;
      } else {
        FAIL("an obstacle of unexpected size " << w << " x " << h << " steps");
      }
    }
  }
  CHECK(pits > 0);
  CHECK(pits % 2 == 0);  // walls come in pairs
  CHECK(stumps > 0);
  CHECK(stairs >= 3);
}

TEST_CASE("regenerating into a used Terrain replaces it") {
  EnvRng rng(1);
  Terrain t;
  generate_terrain(true, rng, t);
  generate_terrain(false, rng, t);
  CHECK(t.x.size() == 200);
  CHECK(t.obstacles.empty());
}
