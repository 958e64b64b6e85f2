#include "koop/envs/walker2d.hpp"

#include <cmath>
#include <string>

#include "koop/envs/locomotor_planar.hpp"

namespace koop::envs {

namespace {

using locomotor::segment;

/// walker2d.xml as pybullet reads it (density 1000), with Walker2D's power 0.4 and foot power_coef 30.
locomotor::Robot walker2d_robot() {
  // ignorey, the torso's pitch hinge, sits at the world origin: the torso's centre is 1.25 m above it.
  locomotor::Robot r = locomotor::planar_robot("Walker2D", 0.4, {segment({0, 0, 1.45}, {0, 0, 1.05}, 0.05)});
  for (const char* side : {"", "_left"}) locomotor::add_planar_leg(r, side, 0.0, 0.2, 30);
  return r;
}

}  // namespace

Walker2D::Walker2D(const Walker2DDef& def)
    : Locomotor("Walker2D", walker2d_robot(), def.max_episode_steps, /*terminate_when_dead=*/true, View::Side) {}

double Walker2D::alive_bonus(double z, double pitch, const Eigen::VectorXd&) const {
  return z > 0.8 && std::abs(pitch) < 1.0 ? 1.0 : -1.0;
}

}  // namespace koop::envs
