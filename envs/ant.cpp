#include "koop/envs/ant.hpp"

#include <numbers>

#include "koop/envs/locomotor_model.hpp"

namespace koop::envs {

namespace {

using locomotor::Body;
using locomotor::Geom;
using locomotor::Joint;

constexpr double kLegRadius = 0.08;
constexpr double kDeg = std::numbers::pi / 180;  // ant.xml gives angles in degrees

Geom segment(const Eigen::Vector3d& to) {
  Geom g;
  g.kind = Geom::Kind::FromTo;
  g.b = to;
  g.radius = kLegRadius;
  return g;
}

/// One leg of ant.xml: a capsule fixed to the torso, the hip (about z) with the aux capsule, the ankle with the foot.
void add_leg(locomotor::Robot& r, const char* leg, const char* aux, const char* foot, double sx, double sy,
             const Eigen::Vector3d& ankle_axis, double ankle_lower, double ankle_upper) {
  const Eigen::Vector3d d(sx, sy, 0);
  Body upper;
  upper.name = leg;
  upper.geoms = {segment(0.2 * d)};
  Body hip;
  hip.name = aux;
  hip.parent = static_cast<int>(r.bodies.size());
  hip.joint = Joint::Revolute;
  hip.origin = 0.2 * d;
  hip.axis = Eigen::Vector3d::UnitZ();
  hip.limited = true;
  hip.lower = -40 * kDeg;
  hip.upper = 40 * kDeg;
  hip.geoms = {segment(0.2 * d)};
  hip.power_coef = 100;
  Body ankle;
  ankle.name = foot;
  ankle.parent = hip.parent + 1;
  ankle.joint = Joint::Revolute;
  ankle.origin = 0.2 * d;
  ankle.axis = ankle_axis;
  ankle.limited = true;
  ankle.lower = ankle_lower * kDeg;
  ankle.upper = ankle_upper * kDeg;
  ankle.geoms = {segment(0.4 * d)};
  ankle.power_coef = 100;
  r.bodies.push_back(upper);
  r.bodies.push_back(hip);
  r.bodies.push_back(ankle);
  r.feet.push_back(ankle.parent + 1);
}

/// ant.xml as pybullet reads it (density 1000, the torso a floating base), with Ant's power 2.5.
locomotor::Robot ant() {
  locomotor::Robot r;
  r.name = "Ant";
  r.floating_base = true;
  r.power = 2.5;
  r.friction = 1.5;
  r.base.name = "torso";
  r.base.origin = {0, 0, 0.75};
  Geom sphere;
  sphere.radius = 0.25;
  r.base.geoms = {sphere};
  r.torso = -1;
  add_leg(r, "front_left_leg", "aux_1", "front_left_foot", 1, 1, {-1, 1, 0}, 30, 100);
  add_leg(r, "front_right_leg", "aux_2", "front_right_foot", -1, 1, {1, 1, 0}, -100, -30);
  add_leg(r, "left_back_leg", "aux_3", "left_back_foot", -1, -1, {-1, 1, 0}, -100, -30);
  add_leg(r, "right_back_leg", "aux_4", "right_back_foot", 1, -1, {1, 1, 0}, 30, 100);
  return r;
}

}  // namespace

Ant::Ant(const AntDef& def)
    : Locomotor("Ant", ant(), def.max_episode_steps, /*terminate_when_dead=*/true, View::Oblique) {}

double Ant::alive_bonus(double z, double, const Eigen::VectorXd&) const { return z > 0.26 ? 1.0 : -1.0; }

}  // namespace koop::envs
