#include "envs/walker2d.hpp"

#include <cmath>
#include <numbers>
#include <string>

#include "envs/locomotor_model.hpp"

namespace koop::envs {

namespace {

using locomotor::Body;
using locomotor::Geom;
using locomotor::Joint;

constexpr double kDeg = std::numbers::pi / 180;  // walker2d.xml gives angles in degrees

/// A fromto capsule from `a` to `b`.
Geom segment(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double radius) {
  Geom g;
  g.kind = Geom::Kind::FromTo;
  g.a = a;
  g.b = b;
  g.radius = radius;
  return g;
}

/// A hinge about −y. walker2d.xml is written in world coordinates with every body frame at the origin and each
/// joint at its own `pos`; here each body's origin is moved to its joint, so `pivot` is the joint's world position
/// and `parent_pivot` the parent's.
Body hinge(const char* name, int parent, const Eigen::Vector3d& pivot, const Eigen::Vector3d& parent_pivot,
           double lower_deg, double upper_deg, Geom geom, double coef) {
  Body b;
  b.name = name;
  b.parent = parent;
  b.joint = Joint::Revolute;
  b.origin = pivot - parent_pivot;
  b.axis = -Eigen::Vector3d::UnitY();
  b.limited = true;
  b.lower = lower_deg * kDeg;
  b.upper = upper_deg * kDeg;
  geom.a -= pivot;
  geom.b -= pivot;
  b.geoms = {geom};
  b.power_coef = coef;
  b.far_side = std::string(name).ends_with("_left");
  return b;
}

/// walker2d.xml as pybullet reads it (density 1000), with Walker2D's power 0.4 and foot power_coef 30.
locomotor::Robot walker() {
  locomotor::Robot r;
  r.name = "Walker2D";
  r.power = 0.4;
  r.friction = 0.8;
  Body rootx;
  rootx.name = "ignorex";
  rootx.joint = Joint::Prismatic;
  rootx.axis = Eigen::Vector3d::UnitX();
  Body rootz;
  rootz.name = "ignorez";
  rootz.parent = 0;
  rootz.joint = Joint::Prismatic;
  rootz.axis = Eigen::Vector3d::UnitZ();
  Body torso;
  torso.name = "torso";
  torso.parent = 1;
  torso.joint = Joint::Revolute;  // ignorey, at the world origin: the torso's centre is 1.25 m above it
  torso.axis = Eigen::Vector3d::UnitY();
  torso.geoms = {segment({0, 0, 1.45}, {0, 0, 1.05}, 0.05)};
  r.bodies = {rootx, rootz, torso};
  r.torso = 2;
  const Eigen::Vector3d hip(0, 0, 1.05), knee(0, 0, 0.6), ankle(0, 0, 0.1), origin(0, 0, 0);
  for (const char* side : {"", "_left"}) {
    const int thigh = static_cast<int>(r.bodies.size());
    const std::string s(side);
    r.bodies.push_back(hinge(("thigh" + s).c_str(), 2, hip, origin, -150, 0, segment(hip, knee, 0.05), 100));
    r.bodies.push_back(hinge(("leg" + s).c_str(), thigh, knee, hip, -150, 0, segment(knee, ankle, 0.04), 100));
    r.bodies.push_back(hinge(("foot" + s).c_str(), thigh + 1, ankle, knee, -45, 45,
                             segment(ankle, ankle + Eigen::Vector3d(0.2, 0, 0), 0.06), 30));
    r.feet.push_back(thigh + 2);
  }
  return r;
}

}  // namespace

Walker2D::Walker2D(const Walker2DDef& def)
    : Locomotor("Walker2D", walker(), def.max_episode_steps, /*terminate_when_dead=*/true, View::Side) {}

double Walker2D::alive_bonus(double z, double pitch, const Eigen::VectorXd&) const {
  return z > 0.8 && std::abs(pitch) < 1.0 ? 1.0 : -1.0;
}

}  // namespace koop::envs
