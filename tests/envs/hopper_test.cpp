// Hopper: the model pybullet builds from hopper.xml (masses, torques, ranges), its alive rule and termination.

#include <doctest/doctest.h>

#include <cmath>

#include "koop/envs/hopper.hpp"

using namespace koop::envs;

TEST_CASE("masses from density 1000, total 15.82 kg") {
  Hopper h;
  // Capsules: pi r^2 L + 4/3 pi r^3 at 1000 kg/m^3.
  CHECK(h.body_mass("torso") == doctest::Approx(3.665).epsilon(1e-3));  // r 0.05, L 0.40
  CHECK(h.body_mass("thigh") == doctest::Approx(4.058).epsilon(1e-3));  // r 0.05, L 0.45
  CHECK(h.body_mass("leg") == doctest::Approx(2.781).epsilon(1e-3));    // r 0.04, L 0.50
  CHECK(h.body_mass("foot") == doctest::Approx(5.316).epsilon(1e-3));   // r 0.06, L 0.39
  CHECK(h.total_mass() == doctest::Approx(15.820).epsilon(1e-4));
}

TEST_CASE("joint order, ranges and peak torques") {
  Hopper h;
  const double d = M_PI / 180;
  Eigen::VectorXd lower(3), upper(3), torque(3);
  lower << -150 * d, -150 * d, -45 * d;
  upper << 0, 0, 45 * d;
  torque << 75, 75, 75;
  CHECK(h.joint_lower().isApprox(lower, 1e-12));
  CHECK(h.joint_upper().isApprox(upper, 1e-12));
  CHECK(h.max_torques().isApprox(torque, 1e-12));
  CHECK(h.foot_names() == std::vector<std::string>{"foot"});
}

TEST_CASE("reset: torso centre at 1.25 m, joints within 0.1 rad of 0, the foot lands") {
  Hopper h;
  for (std::uint64_t seed = 0; seed < 10; ++seed) {
    h.reset(seed);
    const Locomotor::State s = h.state();
    CHECK(s.torso_position.isApprox(Eigen::Vector3d(0, 0, 1.25)));
    CHECK(s.joint_pos.cwiseAbs().maxCoeff() <= 0.1);
  }
  // The foot's capsule (radius 0.06 around z = 0.1) starts 4 cm above the floor: the first steps land it.
  h.reset(0);
  for (int i = 0; i < 10; ++i) h.step(Eigen::VectorXd::Zero(3));
  CHECK(h.touches_floor("foot"));
}

TEST_CASE("alive and termination: the torso's centre above 0.8 m and |pitch| < 1") {
  Hopper h;
  h.reset(0);
  Locomotor::State s = h.state();
  s.torso_orientation = Eigen::Quaterniond(Eigen::AngleAxisd(1.1, Eigen::Vector3d::UnitY()));
  s.torso_position.z() = 3.0;
  h.set_state(s);
  StepResult r = h.step(Eigen::VectorXd::Zero(3));
  CHECK(h.reward_terms().alive == -1);
  CHECK(r.terminated);

  EnvRng rng(4);
  h.reset(2);
  int deaths = 0;
  for (int i = 0; i < 500; ++i) {
    Eigen::VectorXd a(3);
    for (int k = 0; k < 3; ++k) a[k] = rng.uniform(-1, 1);
    r = h.step(a);
    const double z = h.state().torso_position.z(), pitch = h.torso_rpy()[1];
    CHECK(h.reward_terms().alive == (z > 0.8 && std::abs(pitch) < 1.0 ? 1.0 : -1.0));
    CHECK(r.terminated == (h.reward_terms().alive < 0));
    if (r.done()) {
      ++deaths;
      h.reset();
    }
  }
  CHECK(deaths > 5);
}
