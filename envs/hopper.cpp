#include "envs/hopper.hpp"

#include <cmath>

#include "envs/locomotor_planar.hpp"

namespace koop::envs {

namespace {

using locomotor::planar_hinge;
using locomotor::segment;

/// hopper.xml as pybullet reads it (density 1000): walker2d.xml's torso and one leg, with a longer foot reaching
/// 0.13 m behind the ankle and 0.26 m ahead; every hinge has power_coef 100.
locomotor::Robot hopper() {
  locomotor::Robot r = locomotor::planar_robot("Hopper", 0.75, {segment({0, 0, 1.45}, {0, 0, 1.05}, 0.05)});
  const Eigen::Vector3d hip(0, 0, 1.05), knee(0, 0, 0.6), ankle(0, 0, 0.1), origin(0, 0, 0);
  r.bodies.push_back(planar_hinge("thigh", 2, hip, origin, -150, 0, segment(hip, knee, 0.05), 100));
  r.bodies.push_back(planar_hinge("leg", 3, knee, hip, -150, 0, segment(knee, ankle, 0.04), 100));
  r.bodies.push_back(planar_hinge("foot", 4, ankle, knee, -45, 45,
                                  segment(ankle - Eigen::Vector3d(0.13, 0, 0), ankle + Eigen::Vector3d(0.26, 0, 0), 0.06),
                                  100));
  r.feet.push_back(5);
  return r;
}

}  // namespace

Hopper::Hopper(const HopperDef& def)
    : Locomotor("Hopper", hopper(), def.max_episode_steps, /*terminate_when_dead=*/true, View::Side) {}

double Hopper::alive_bonus(double z, double pitch, const Eigen::VectorXd&) const {
  return z > 0.8 && std::abs(pitch) < 1.0 ? 1.0 : -1.0;
}

}  // namespace koop::envs
