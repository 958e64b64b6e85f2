// HalfCheetah: the model pybullet builds from half_cheetah.xml (masses, inertias, torques, ranges), its alive rule,
// and what happens to a joint that starts outside its range.

#include <doctest/doctest.h>

#include <cmath>

#include "koop/envs/half_cheetah.hpp"

using namespace koop::envs;

TEST_CASE("masses from density 1000 and the feet's <inertial mass=10>") {
  HalfCheetah c;
  CHECK(c.body_mass("torso") == doctest::Approx(9.4573).epsilon(1e-4));  // bullet3 issue 1873 prints 9.45733
  CHECK(c.body_mass("bthigh") == doctest::Approx(2.336).epsilon(1e-3));
  CHECK(c.body_mass("bshin") == doctest::Approx(2.402).epsilon(1e-3));
  CHECK(c.body_mass("bfoot") == 10);
  CHECK(c.body_mass("fthigh") == doctest::Approx(2.176).epsilon(1e-3));
  CHECK(c.body_mass("fshin") == doctest::Approx(1.817).epsilon(1e-3));
  CHECK(c.body_mass("ffoot") == 10);
  CHECK(c.body_mass("ignorex") == 0);
  CHECK(c.total_mass() == doctest::Approx(38.19).epsilon(1e-4));
  CHECK_THROWS_AS(c.body_mass("tail"), EnvError);
}

TEST_CASE("inertias: Bullet's box-of-bounds estimate of each body's capsules") {
  HalfCheetah c;
  struct Expect {
    const char* body;
    double x, y, z;
  };
  // From half_cheetah.xml's capsules at density 1000, computed by hand to about 2 digits.
  for (const Expect& e : {Expect{"torso", 0.089, 1.467, 1.391}, Expect{"bthigh", 0.027, 0.043, 0.020},
                          Expect{"bshin", 0.015, 0.044, 0.033}, Expect{"bfoot", 0.079, 0.095, 0.029},
                          Expect{"fthigh", 0.025, 0.035, 0.014}, Expect{"fshin", 0.015, 0.023, 0.011},
                          Expect{"ffoot", 0.056, 0.085, 0.043}}) {
    CAPTURE(e.body);
    const Eigen::Vector3d i = c.body_inertia(e.body);
    CHECK(i.x() == doctest::Approx(e.x).epsilon(0.05));
    CHECK(i.y() == doctest::Approx(e.y).epsilon(0.05));
    CHECK(i.z() == doctest::Approx(e.z).epsilon(0.05));
  }
}

TEST_CASE("joint order, ranges and peak torques") {
  HalfCheetah c;
  Eigen::VectorXd lower(6), upper(6), torque(6);
  lower << -0.52, -0.785, -0.4, -1.5, -1.2, -3.1;
  upper << 1.05, 0.785, 0.785, 0.8, 1.1, -0.3;
  torque << 108, 81, 54, 126, 54, 27;
  CHECK(c.joint_lower() == lower);
  CHECK(c.joint_upper() == upper);
  CHECK(c.max_torques().isApprox(torque, 1e-12));
}

TEST_CASE("reset: torso at 0.7 m at rest, every joint within 0.1 rad of 0") {
  HalfCheetah c;
  for (std::uint64_t seed = 0; seed < 20; ++seed) {
    c.reset(seed);
    const Locomotor::State s = c.state();
    CHECK(s.torso_position.isApprox(Eigen::Vector3d(0, 0, 0.7)));
    CHECK(s.torso_velocity.norm() == 0);
    CHECK(s.joint_pos.cwiseAbs().maxCoeff() <= 0.1);
    CHECK(s.joint_vel.norm() == 0);
    CHECK(c.initial_z() == doctest::Approx(0.7));
  }
}

TEST_CASE("alive: -1 past |pitch| 1 or after a thigh or shin touched the floor, and the episode goes on") {
  HalfCheetah c;
  c.reset(0);
  Locomotor::State s = c.state();
  s.torso_position.z() = 3.0;  // far above the floor
  s.torso_orientation = Eigen::Quaterniond(Eigen::AngleAxisd(1.2, Eigen::Vector3d::UnitY()));
  c.set_state(s);
  StepResult r = c.step(Eigen::VectorXd::Zero(6));
  CHECK(c.torso_rpy()[1] > 1.0);
  CHECK(c.reward_terms().alive == -1);
  CHECK_FALSE(r.terminated);

  c.reset(0);
  s = c.state();
  s.torso_orientation = Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitY()));
  s.torso_position.z() = 2.0;
  c.set_state(s);
  r = c.step(Eigen::VectorXd::Zero(6));
  const Locomotor::RewardTerms t = c.reward_terms();
  CHECK(t.alive == 1);
  CHECK(r.reward == doctest::Approx(1 + t.progress + t.electricity + t.joints_at_limit));

  // Lying on its back: the thighs touch, and the next step's alive is -1.
  c.reset(0);
  s = c.state();
  s.torso_orientation = Eigen::Quaterniond(Eigen::AngleAxisd(3.1, Eigen::Vector3d::UnitY()));
  s.torso_position.z() = 0.3;
  c.set_state(s);
  int dead = 0;
  for (int i = 0; i < 50; ++i) {
    const bool knees = c.touches_floor("bthigh") || c.touches_floor("bshin") || c.touches_floor("fthigh") ||
                       c.touches_floor("fshin");
    REQUIRE_FALSE(c.step(Eigen::VectorXd::Zero(6)).terminated);
    if (knees) CHECK(c.reward_terms().alive == -1);
    dead += c.reward_terms().alive < 0;
  }
  CHECK(dead > 0);
}

TEST_CASE("the body stays in the x-z plane") {
  HalfCheetah c;
  c.reset(4);
  EnvRng rng(4);
  for (int i = 0; i < 300; ++i) {
    Eigen::VectorXd a(6);
    for (int k = 0; k < 6; ++k) a[k] = rng.uniform(-1, 1);
    c.step(a);
  }
  const Locomotor::State s = c.state();
  CHECK(s.torso_position.y() == 0);
  CHECK(s.torso_velocity.y() == 0);
  CHECK(std::abs(c.torso_rpy()[0]) + std::abs(c.torso_rpy()[2]) < 1e-12);  // a pure pitch (while |pitch| < pi/2)
}

TEST_CASE("zero torque: a joint reset outside its range is kept from going further out, not pushed back in") {
  // ffoot's range is [-3.1, -0.3]; resets put it near 0. Pressed outwards with its full torque, in the air, it
  // stays where it started instead of being driven back to -0.3 (the limit only stops it going further out).
  HalfCheetah c;
  c.reset(0);
  Locomotor::State s = c.state();
  s.torso_position.z() = 5.0;
  s.joint_pos[5] = 0.0;
  c.set_state(s);
  Eigen::VectorXd a = Eigen::VectorXd::Zero(6);
  a[5] = 1.0;
  for (int i = 0; i < 30; ++i) c.step(a);
  CHECK(c.state().joint_pos[5] == doctest::Approx(0.0).epsilon(0.05));
  // Zero action from a reset: the cheetah folds onto the floor and loses its alive bonus, but never terminates.
  c.reset(1);
  int dead = 0;
  for (int i = 0; i < 200; ++i) {
    REQUIRE_FALSE(c.step(Eigen::VectorXd::Zero(6)).done());
    dead += c.reward_terms().alive < 0;
  }
  CHECK(dead > 150);
  CHECK(c.state().torso_position.z() < 0.5);
}
