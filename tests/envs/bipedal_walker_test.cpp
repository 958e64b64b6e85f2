// BipedalWalker: observation layout, the shaping reward on steps we can compute, falls, the finish line, a scripted
// stance that keeps the hull up, determinism and the blow-up guard.

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>

#include "koop/envs/bipedal_walker.hpp"
#include "koop/envs/walker_constants.hpp"

using namespace koop::envs;
using namespace koop::envs::walker;

namespace {

double shaping(const BipedalWalker::Hull& h) { return 130.0 * h.x / 30.0 - 5.0 * std::abs(h.angle); }

Eigen::VectorXd random_action(EnvRng& rng, double bound = 1.0) {
  Eigen::VectorXd a(4);
  for (int k = 0; k < 4; ++k) a[k] = rng.uniform(-bound, bound);
  return a;
}

/// A wide, slightly crouched stance held by proportional-derivative control of the four joints: one leg forward,
/// one back, so the walker stands like a tripod without balancing.
Eigen::VectorXd stance(const Eigen::VectorXd& obs) {
  Eigen::VectorXd a(4);
  for (int leg = 0; leg < 2; ++leg) {
    const double hip = obs[4 + 5 * leg], hip_speed = obs[5 + 5 * leg] * kSpeedHip;
    const double knee = obs[6 + 5 * leg] - 1.0, knee_speed = obs[7 + 5 * leg] * kSpeedKnee;
    const double hip_target = leg == 0 ? 0.6 : -0.6, knee_target = -0.5;
    a[2 * leg] = std::clamp(2.0 * (hip_target - hip) - 0.1 * hip_speed, -1.0, 1.0);
    a[2 * leg + 1] = std::clamp(2.0 * (knee_target - knee) - 0.1 * knee_speed, -1.0, 1.0);
  }
  return a;
}

}  // namespace

TEST_CASE("spec: 24 observations, 4 actions in [-1, 1], 1600 or 2000 steps") {
  BipedalWalker normal, hard(BipedalWalkerDef{.hardcore = true});
  CHECK(normal.spec().obs_dim == 24);
  CHECK(normal.spec().act_dim == 4);
  CHECK(normal.spec().act_low == Eigen::VectorXd::Constant(4, -1));
  CHECK(normal.spec().max_episode_steps == 1600);
  CHECK(hard.spec().max_episode_steps == 2000);
  CHECK(hard.spec().name == "BipedalWalkerHardcore");
}

TEST_CASE("the first observation: hull state, joints, contacts and lidar where they belong") {
  BipedalWalker w;
  const Eigen::VectorXd obs = w.reset(3);
  const BipedalWalker::Hull h = w.hull();
  CHECK(obs[0] == doctest::Approx(h.angle));
  CHECK(obs[1] == doctest::Approx(2.0 * h.angular_velocity / 50));
  CHECK(obs[2] == doctest::Approx(0.3 * h.vx * 20.0 / 50));
  CHECK(obs[3] == doctest::Approx(0.3 * h.vy * (400.0 / 30) / 50));
  CHECK(std::abs(h.x - kStartX) < 0.1);
  CHECK(std::abs(h.y - kStartY) < 0.1);
  CHECK(std::abs(obs[4]) < 0.2);            // hips start near their reference angle
  CHECK(std::abs(obs[6] - 1.0) < 0.2);      // knees near 0, shown as angle + 1
  CHECK((obs[8] == 0 || obs[8] == 1));
  CHECK((obs[13] == 0 || obs[13] == 1));
  // On the flat start pad the downward ray measures the hull's height above the ground.
  CHECK(obs[14] == doctest::Approx((h.y - kTerrainHeight) / kLidarRange).epsilon(1e-4));
  for (int i = 1; i < 10; ++i) {
    const double slanted = (h.y - kTerrainHeight) / std::cos(1.5 * i / 10.0) / kLidarRange;
    CHECK(obs[14 + i] == doctest::Approx(std::min(slanted, 1.0)).epsilon(1e-4));
  }
}

TEST_CASE("reward = change of 130 x / 30 - 5 |angle| minus 0.028 per unit of clipped action") {
  BipedalWalker w;
  EnvRng rng(11);
  w.reset(7);
  int checked = 0;
  for (int i = 0; i < 200; ++i) {
    const BipedalWalker::Hull before = w.hull();
    const Eigen::VectorXd a = random_action(rng, 1.5);
    const StepResult r = w.step(a);
    if (r.terminated) break;
    const double torque_cost = 0.00035 * 80 * a.cwiseAbs().cwiseMin(1.0).sum();
    CHECK(r.reward == doctest::Approx(shaping(w.hull()) - shaping(before) - torque_cost).epsilon(1e-9));
    ++checked;
  }
  CHECK(checked > 20);
}

TEST_CASE("a hull touching the ground sets the reward to -100 and terminates") {
  // Both hips and knees driven one way at full torque topple the walker within a second.
  for (std::uint64_t seed = 0; seed < 3; ++seed) {
    CAPTURE(seed);
    BipedalWalker w;
    w.reset(seed);
    StepResult r;
    int steps = 0;
    do {
      CHECK_FALSE(w.hull_touched());
      r = w.step(Eigen::VectorXd::Ones(4));
      ++steps;
    } while (!r.done() && steps < 200);
    CHECK(w.hull_touched());
    CHECK(r.terminated);
    CHECK_FALSE(r.truncated);
    CHECK(r.reward == -100);
  }
}

TEST_CASE("leaving the track at x < 0 is a fall; passing the finish line terminates without penalty") {
  BipedalWalker back;
  back.reset(1);
  back.move_walker(-back.hull().x - 2.0, 0);
  StepResult r = back.step(Eigen::VectorXd::Zero(4));
  CHECK(r.terminated);
  CHECK(r.reward == -100);

  BipedalWalker ahead;
  ahead.reset(1);
  const Terrain& t = ahead.terrain();
  const double x0 = ahead.hull().x, s0 = shaping(ahead.hull());
  ahead.move_walker(kFinishX + 0.5 - x0, t.y[kTerrainLength - kTerrainGrass] - kTerrainHeight);
  r = ahead.step(Eigen::VectorXd::Zero(4));
  CHECK(r.terminated);
  CHECK_FALSE(ahead.hull_touched());
  CHECK(r.reward == doctest::Approx(shaping(ahead.hull()) - s0).epsilon(1e-9));
  CHECK(r.reward > 300);
}

TEST_CASE("a scripted stance keeps the hull off the ground for 500 steps") {
  for (std::uint64_t seed = 0; seed < 3; ++seed) {
    CAPTURE(seed);
    BipedalWalker w;
    Eigen::VectorXd obs = w.reset(seed);
    for (int i = 0; i < 500; ++i) {
      const StepInfo r = w.step_into(stance(obs), obs);
      REQUIRE_FALSE(r.done());
    }
    CHECK_FALSE(w.hull_touched());
    CHECK(w.hull().y > kTerrainHeight + 1.5);
    CHECK(std::abs(w.hull().angle) < 0.6);
    CHECK(obs[8] + obs[13] >= 1);  // standing on at least one foot
  }
}

TEST_CASE("standing until the time limit truncates at 1600 steps (2000 in hardcore mode) without terminating") {
  for (bool hardcore : {false, true}) {
    CAPTURE(hardcore);
    BipedalWalker w(BipedalWalkerDef{.hardcore = hardcore});
    Eigen::VectorXd obs = w.reset(1);
    StepInfo r;
    int steps = 0;
    do {
      r = w.step_into(stance(obs), obs);
      ++steps;
    } while (!r.done());
    CHECK(steps == (hardcore ? 2000 : 1600));
    CHECK(r.truncated);
    CHECK_FALSE(r.terminated);
  }
}

TEST_CASE("the same seed gives the same episode, whatever the env did before") {
  BipedalWalker used(BipedalWalkerDef{.hardcore = true}), fresh(BipedalWalkerDef{.hardcore = true});
  EnvRng rng(5);
  used.reset(9);
  for (int i = 0; i < 400; ++i) {
    if (used.needs_reset()) used.reset();
    used.step(random_action(rng));
  }
  used.reset(77);
  fresh.reset(77);
  CHECK(used.terrain().y == fresh.terrain().y);
  EnvRng actions(6);
  for (int i = 0; i < 300; ++i) {
    const Eigen::VectorXd a = random_action(actions);
    const StepResult ru = used.step(a), rf = fresh.step(a);
    REQUIRE(ru.observation == rf.observation);
    REQUIRE(ru.reward == rf.reward);
    REQUIRE(ru.terminated == rf.terminated);
    if (ru.done()) break;
  }
}

TEST_CASE("a non-finite hull state ends the episode with the flag instead of reaching Box2D") {
  BipedalWalker w;
  w.reset(2);
  w.step(Eigen::VectorXd::Zero(4));
  w.set_hull_velocity(NAN, 0);
  const StepResult r = w.step(Eigen::VectorXd::Zero(4));
  CHECK(r.physics_error);
  CHECK(r.terminated);
  CHECK(r.observation.allFinite());
  w.reset(2);
  CHECK_FALSE(w.step(Eigen::VectorXd::Zero(4)).physics_error);
}

TEST_CASE("the scene: a camera box following the hull, the hull polygon, ground and lidar") {
  BipedalWalker w;
  w.reset(0);
  const Scene s = w.scene();
  const double x = w.hull().x;
  CHECK(s.camera.x_min == doctest::Approx(x - 4.0));
  CHECK(s.camera.x_max - s.camera.x_min == doctest::Approx(20.0));
  CHECK(s.camera.y_max == doctest::Approx(400.0 / 30));
  int polygons = 0, lines = 0, five_sided = 0;
  for (const Shape& shape : s.shapes) {
    if (const auto* p = std::get_if<Polygon>(&shape)) {
      ++polygons;
      five_sided += p->points.size() == 5;
    }
    lines += std::holds_alternative<Line>(shape);
  }
  CHECK(five_sided == 1);   // the hull
  CHECK(polygons > 40);     // ground strips in view, legs, flags
  CHECK(lines >= 10);       // lidar rays and flag poles
}
