#include "koop/envs/hopper.hpp"

#include <cmath>

#include "koop/envs/locomotor_planar.hpp"

namespace koop::envs {

namespace {

using locomotor::segment;

/// hopper.xml as pybullet reads it (density 1000): walker2d.xml's torso and one leg, with a longer foot reaching
/// 0.13 m behind the ankle and 0.26 m ahead; every hinge has power_coef 100.
locomotor::Robot hopper() {
  locomotor::Robot r = locomotor::planar_robot("Hopper", 0.75, {segment({0, 0, 1.45}, {0, 0, 1.05}, 0.05)});
  locomotor::add_planar_leg(r, "", -0.13, 0.26, 100);
  return r;
}

}  // namespace

Hopper::Hopper(const HopperDef& def)
    : Locomotor("Hopper", hopper(), def.max_episode_steps, /*terminate_when_dead=*/true, View::Side) {}

double Hopper::alive_bonus(double z, double pitch, const Eigen::VectorXd&) const {
  return z > 0.8 && std::abs(pitch) < 1.0 ? 1.0 : -1.0;
}

}  // namespace koop::envs
