// Ant: the model pybullet builds from ant.xml (masses, inertias, torques, leg geometry), its termination, and the
// zero-torque fall that the ankles' out-of-range start predicts.

#include <doctest/doctest.h>

#include <cmath>

#include "koop/envs/ant.hpp"

using namespace koop::envs;

TEST_CASE("masses from density 1000: sphere torso and capsule legs") {
  Ant a;
  CHECK(a.body_mass("torso") == doctest::Approx(65.450).epsilon(1e-4));
  for (const char* leg : {"front_left_leg", "aux_1", "right_back_leg", "aux_4"})
    CHECK(a.body_mass(leg) == doctest::Approx(7.832).epsilon(1e-4));
  for (const char* foot : {"front_left_foot", "front_right_foot", "left_back_foot", "right_back_foot"})
    CHECK(a.body_mass(foot) == doctest::Approx(13.518).epsilon(1e-4));
  CHECK(a.total_mass() == doctest::Approx(182.18).epsilon(1e-4));
  CHECK(a.body_names().size() == 13);
}

TEST_CASE("inertias: the sphere exactly, the capsules by Bullet's box-of-bounds estimate") {
  Ant a;
  const double sphere = 0.4 * a.body_mass("torso") * 0.25 * 0.25;
  CHECK(a.body_inertia("torso").isApprox(Eigen::Vector3d::Constant(sphere), 1e-12));
  const Eigen::Vector3d leg = a.body_inertia("aux_2"), foot = a.body_inertia("left_back_foot");
  CHECK(leg.x() == doctest::Approx(0.101).epsilon(0.05));
  CHECK(leg.z() == doctest::Approx(0.169).epsilon(0.05));
  CHECK(foot.x() == doctest::Approx(0.382).epsilon(0.05));
  CHECK(foot.z() == doctest::Approx(0.707).epsilon(0.05));
}

TEST_CASE("joint order, ranges and 250 N m torques") {
  Ant a;
  const double d = M_PI / 180;
  Eigen::VectorXd lower(8), upper(8);
  lower << -40 * d, 30 * d, -40 * d, -100 * d, -40 * d, -100 * d, -40 * d, 30 * d;
  upper << 40 * d, 100 * d, 40 * d, -30 * d, 40 * d, -30 * d, 40 * d, 100 * d;
  CHECK(a.joint_lower().isApprox(lower, 1e-12));
  CHECK(a.joint_upper().isApprox(upper, 1e-12));
  CHECK(a.max_torques() == Eigen::VectorXd::Constant(8, 250));
}

TEST_CASE("every ankle range bends its foot downwards") {
  Ant a;
  a.reset(0);
  Locomotor::State s = a.state();
  s.torso_position.z() = 3.0;
  for (int leg = 0; leg < 4; ++leg) {
    const int ankle = 2 * leg + 1;
    s.joint_pos[ankle] = 0.5 * (a.joint_lower()[ankle] + a.joint_upper()[ankle]);
  }
  s.joint_pos[0] = 0.2;
  a.set_state(s);
  a.step(Eigen::VectorXd::Zero(8));
  // Feet hang below the torso: the parts' lowest points reach the floor first when dropped.
  for (int i = 0; i < 200 && !a.touches_floor("front_left_foot"); ++i) a.step(Eigen::VectorXd::Zero(8));
  CHECK(a.touches_floor("front_left_foot"));
  CHECK(a.touches_floor("front_right_foot"));
  CHECK(a.touches_floor("left_back_foot"));
  CHECK(a.touches_floor("right_back_foot"));
  CHECK_FALSE(a.touches_floor("torso"));
  CHECK(a.state().torso_position.z() > 0.26);
}

TEST_CASE("terminated, with alive -1, once the torso is at or below 0.26 m") {
  Ant a;
  a.reset(0);
  Locomotor::State s = a.state();
  s.torso_position.z() = 0.255;
  a.set_state(s);
  const StepResult r = a.step(Eigen::VectorXd::Zero(8));
  CHECK(a.state().torso_position.z() <= 0.26);
  CHECK(r.terminated);
  CHECK_FALSE(r.physics_error);
  CHECK(a.reward_terms().alive == -1);
}

TEST_CASE("zero torque: with its ankles reset outside their ranges, the ant sinks onto its torso and dies") {
  // U(-0.1, 0.1) is outside every ankle range (|30..100| degrees); the limit constraints only stop the ankles from
  // going further out, so the legs lie flat and the torso (r 0.25 m) ends on the floor.
  Ant a;
  for (std::uint64_t seed = 0; seed < 3; ++seed) {
    CAPTURE(seed);
    a.reset(seed);
    const Locomotor::State start = a.state();
    CHECK(start.torso_position.isApprox(Eigen::Vector3d(0, 0, 0.75)));
    CHECK(start.joint_pos.cwiseAbs().maxCoeff() <= 0.1);
    int steps = 0;
    StepResult r;
    do {
      r = a.step(Eigen::VectorXd::Zero(8));
      ++steps;
    } while (!r.done());
    CHECK(r.terminated);
    CHECK(steps < 60);
    CHECK(a.state().torso_position.z() == doctest::Approx(0.25).epsilon(0.01));
    for (int leg = 0; leg < 4; ++leg) CHECK(std::abs(a.state().joint_pos[2 * leg + 1]) < 30 * M_PI / 180);
  }
  // Random actions keep it up: the legs push, and the torso stays well above the floor.
  EnvRng rng(5);
  a.reset(0);
  double lowest = 1;
  for (int i = 0; i < 500; ++i) {
    Eigen::VectorXd u(8);
    for (int k = 0; k < 8; ++k) u[k] = rng.uniform(-1, 1);
    REQUIRE_FALSE(a.step(u).done());
    lowest = std::min(lowest, a.state().torso_position.z());
  }
  CHECK(lowest > 0.3);
}
