// The walker's Box2D world: bodies, fixtures and joints as specified, and the lidar (which intersects the terrain
// geometry directly) against Box2D's own world ray cast.

#include <doctest/doctest.h>

#include <cmath>

#include "koop/envs/walker_constants.hpp"
#include "koop/envs/walker_world.hpp"

using namespace koop::envs;
using namespace koop::envs::walker;

namespace {

/// Largest difference between the two casts, and how many rays hit something.
std::pair<double, int> compare_casts(WalkerWorld& w) {
  w.cast_lidar();
  const std::array<float, kLidarRays> reference = w.cast_lidar_box2d();
  double worst = 0;
  int hits = 0;
  for (int i = 0; i < kLidarRays; ++i) {
    worst = std::max(worst, std::abs(static_cast<double>(w.lidar()[i]) - reference[i]));
    hits += reference[i] < 1;
  }
  return {worst, hits};
}

}  // namespace

TEST_CASE("hull, legs and joints have the specified masses, filters, limits and reference angles") {
  EnvRng rng(0);
  WalkerWorld w;
  w.build(false, rng);
  CHECK(w.world().GetGravity().y == doctest::Approx(-10));
  CHECK(w.hull().GetMass() == doctest::Approx(5.42).epsilon(2e-3));
  for (int side = 0; side < 2; ++side) {
    CAPTURE(side);
    CHECK(w.leg(2 * side).GetMass() == doctest::Approx(0.302).epsilon(2e-3));
    CHECK(w.leg(2 * side + 1).GetMass() == doctest::Approx(0.242).epsilon(2e-3));
    const double start_angle = side == 0 ? -0.05 : 0.05;
    CHECK(w.leg(2 * side).GetAngle() == doctest::Approx(start_angle));
    // Box2D 2.4's GetBodyA/B are not const.
    auto& hip = const_cast<b2RevoluteJoint&>(w.joint(2 * side));
    auto& knee = const_cast<b2RevoluteJoint&>(w.joint(2 * side + 1));
    CHECK(hip.GetBodyA() == &w.hull());
    CHECK(hip.GetBodyB() == &w.leg(2 * side));
    CHECK(knee.GetBodyB() == &w.leg(2 * side + 1));
    CHECK(hip.GetReferenceAngle() == doctest::Approx(start_angle));
    CHECK(knee.GetReferenceAngle() == doctest::Approx(0));
    CHECK(hip.GetLowerLimit() == doctest::Approx(-0.8));
    CHECK(hip.GetUpperLimit() == doctest::Approx(1.1));
    CHECK(knee.GetLowerLimit() == doctest::Approx(-1.6));
    CHECK(knee.GetUpperLimit() == doctest::Approx(-0.1));
    CHECK(hip.IsMotorEnabled());
    CHECK(knee.IsLimitEnabled());
  }
  for (int part = -1; part < 4; ++part) {
    const b2Body& body = part < 0 ? w.hull() : w.leg(part);
    const b2Fixture& f = *body.GetFixtureList();
    CHECK(f.GetFilterData().categoryBits == 0x20);
    CHECK(f.GetFilterData().maskBits == 0x1);
    CHECK(f.GetFriction() == doctest::Approx(part < 0 ? 0.1 : 0.2));
  }
  int edges = 0;
  for (const b2Fixture* f = w.terrain_body().GetFixtureList(); f; f = f->GetNext()) {
    edges += f->GetType() == b2Shape::e_edge;
    CHECK(f->GetFriction() == doctest::Approx(2.5));
    CHECK(f->GetFilterData().categoryBits == 0x1);
  }
  CHECK(edges == 199);
}

TEST_CASE("lidar matches Box2D's ray cast along whole tracks, obstacles included") {
  for (bool hardcore : {false, true}) {
    for (std::uint64_t seed = 0; seed < 4; ++seed) {
      CAPTURE(hardcore);
      CAPTURE(seed);
      EnvRng rng(seed);
      WalkerWorld w;
      w.build(hardcore, rng);
      const Terrain& t = w.terrain();
      int hits = 0, rays = 0;
      // Slide the walker along the track at heights from skimming the ground to out of range.
      for (std::size_t i = 2; i + 2 < t.x.size(); ++i) {
        for (double height : {0.4, 1.5, 3.0, 6.0}) {
          const double x = t.x[i] + 0.37 * kTerrainStep;
          w.move_walker(x - w.hull().GetPosition().x, t.y[i] + height - w.hull().GetPosition().y);
          const auto [worst, n] = compare_casts(w);
          REQUIRE(worst < 2e-5);
          hits += n;
          rays += kLidarRays;
        }
      }
      CHECK(hits > rays / 3);
      CHECK(hits < rays);
    }
  }
}

TEST_CASE("lidar during an episode with random motors matches too") {
  EnvRng rng(3), motors(4);
  WalkerWorld w;
  w.build(true, rng);
  for (int step = 0; step < 300; ++step) {
    double a[4];
    for (double& v : a) v = motors.uniform(-1, 1);
    w.apply_action(a);
    w.step();
    REQUIRE(compare_casts(w).first < 2e-5);
  }
}
