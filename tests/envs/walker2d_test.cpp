// Walker2D: the model pybullet builds from walker2d.xml (masses, torques, ranges), its alive rule and termination.

#include <doctest/doctest.h>

#include <cmath>

#include "koop/envs/walker2d.hpp"

using namespace koop::envs;

TEST_CASE("masses from density 1000, total 23.68 kg") {
  Walker2D w;
  CHECK(w.body_mass("torso") == doctest::Approx(3.665).epsilon(1e-3));
  for (const char* side : {"", "_left"}) {
    const std::string s(side);
    CHECK(w.body_mass("thigh" + s) == doctest::Approx(4.058).epsilon(1e-3));
    CHECK(w.body_mass("leg" + s) == doctest::Approx(2.781).epsilon(1e-3));
    CHECK(w.body_mass("foot" + s) == doctest::Approx(3.167).epsilon(1e-3));
  }
  CHECK(w.total_mass() == doctest::Approx(23.677).epsilon(1e-4));
}

TEST_CASE("joint order, ranges and peak torques") {
  Walker2D w;
  const double d = M_PI / 180;
  Eigen::VectorXd lower(6), upper(6), torque(6);
  lower << -150 * d, -150 * d, -45 * d, -150 * d, -150 * d, -45 * d;
  upper << 0, 0, 45 * d, 0, 0, 45 * d;
  torque << 40, 40, 12, 40, 40, 12;
  CHECK(w.joint_lower().isApprox(lower, 1e-12));
  CHECK(w.joint_upper().isApprox(upper, 1e-12));
  CHECK(w.max_torques().isApprox(torque, 1e-12));
}

TEST_CASE("reset: torso centre at 1.25 m, feet on the floor's level, joints within 0.1 rad of 0") {
  Walker2D w;
  for (std::uint64_t seed = 0; seed < 10; ++seed) {
    w.reset(seed);
    const Locomotor::State s = w.state();
    CHECK(s.torso_position.isApprox(Eigen::Vector3d(0, 0, 1.25)));
    CHECK(s.joint_pos.cwiseAbs().maxCoeff() <= 0.1);
    CHECK(w.initial_z() == doctest::Approx(1.25));
  }
  // The feet's capsules (radius 0.06 around z = 0.1) start 4 cm above the floor: the first steps land them.
  w.reset(0);
  for (int i = 0; i < 10; ++i) w.step(Eigen::VectorXd::Zero(6));
  CHECK((w.touches_floor("foot") || w.touches_floor("foot_left")));
}

TEST_CASE("alive and termination: the torso's centre above 0.8 m and |pitch| < 1") {
  Walker2D w;
  w.reset(0);
  Locomotor::State s = w.state();
  s.torso_orientation = Eigen::Quaterniond(Eigen::AngleAxisd(1.1, Eigen::Vector3d::UnitY()));
  s.torso_position.z() = 3.0;
  w.set_state(s);
  CHECK(w.state().torso_position.isApprox(Eigen::Vector3d(0, 0, 3.0)));
  StepResult r = w.step(Eigen::VectorXd::Zero(6));
  CHECK(w.reward_terms().alive == -1);
  CHECK(r.terminated);

  // Under random actions, every step's alive bonus follows the rule, and only a -1 ends the episode.
  EnvRng rng(4);
  w.reset(2);
  int deaths = 0;
  for (int i = 0; i < 500; ++i) {
    Eigen::VectorXd a(6);
    for (int k = 0; k < 6; ++k) a[k] = rng.uniform(-1, 1);
    r = w.step(a);
    const double z = w.state().torso_position.z(), pitch = w.torso_rpy()[1];
    CHECK(w.reward_terms().alive == (z > 0.8 && std::abs(pitch) < 1.0 ? 1.0 : -1.0));
    CHECK(r.terminated == (w.reward_terms().alive < 0));
    if (r.done()) {
      ++deaths;
      w.reset();
    }
  }
  CHECK(deaths > 5);

  // Without torques it topples within a second.
  w.reset(1);
  int steps = 0;
  do {
    r = w.step(Eigen::VectorXd::Zero(6));
    ++steps;
  } while (!r.done());
  CHECK(r.terminated);
  CHECK(steps < 100);
}
