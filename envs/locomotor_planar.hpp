#pragma once
// The pieces the planar robots of pybullet's MJCF files share (half_cheetah.xml, walker2d.xml, hopper.xml): the three
// root joints (slide x, slide z, hinge y) that hold the torso in the x–z plane and, for the two files written in
// world coordinates, fromto capsules and hinges about −y with each body's origin moved to its joint.

#include <numbers>
#include <string>
#include <utility>
#include <vector>

#include "koop/envs/locomotor_model.hpp"

namespace koop::envs::locomotor {

/// Radians per degree: the planar files give joint ranges in degrees.
inline constexpr double kDegree = std::numbers::pi / 180;

/// A fromto capsule from `a` to `b` (world coordinates, as the file writes them).
inline Geom segment(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double radius) {
  Geom g;
  g.kind = Geom::Kind::FromTo;
  g.a = a;
  g.b = b;
  g.radius = radius;
  return g;
}

/// A hinge about −y at world position `pivot`, hanging from the body whose joint is at `parent_pivot`, limited to
/// [lower_deg, upper_deg], carrying `geom` and actuated with `power_coef`. Names ending in "_left" are drawn behind.
inline Body planar_hinge(const char* name, int parent, const Eigen::Vector3d& pivot,
                         const Eigen::Vector3d& parent_pivot, double lower_deg, double upper_deg, Geom geom,
                         double power_coef) {
  Body b;
  b.name = name;
  b.parent = parent;
  b.joint = Joint::Revolute;
  b.origin = pivot - parent_pivot;
  b.axis = -Eigen::Vector3d::UnitY();
  b.limited = true;
  b.lower = lower_deg * kDegree;
  b.upper = upper_deg * kDegree;
  geom.a -= pivot;
  geom.b -= pivot;
  b.geoms = {geom};
  b.power_coef = power_coef;
  b.far_side = std::string(name).ends_with("_left");
  return b;
}

/// A robot whose torso, made of `torso_geoms`, moves in the x–z plane on the root joints ignorex, ignorez and
/// ignorey, `root_height` above the world origin (each a massless dummy in pybullet, the first two collapsed here
/// into slides); returns it with bodies 0–2 set and `torso` = 2.
inline Robot planar_robot(const char* name, double power, std::vector<Geom> torso_geoms, double root_height = 0) {
  Robot r;
  r.name = name;
  r.power = power;
  r.friction = 0.8;
  Body rootx;
  rootx.name = "ignorex";
  rootx.joint = Joint::Prismatic;
  rootx.origin = {0, 0, root_height};
  rootx.axis = Eigen::Vector3d::UnitX();
  Body rootz;
  rootz.name = "ignorez";
  rootz.parent = 0;
  rootz.joint = Joint::Prismatic;
  rootz.axis = Eigen::Vector3d::UnitZ();
  Body torso;
  torso.name = "torso";
  torso.parent = 1;
  torso.joint = Joint::Revolute;
  torso.axis = Eigen::Vector3d::UnitY();
  torso.geoms = std::move(torso_geoms);
  r.bodies = {rootx, rootz, torso};
  r.torso = 2;
  return r;
}

/// Adds the leg walker2d.xml and hopper.xml share below the torso of a planar_robot(): thigh (hip at z 1.05) and
/// leg (knee at 0.6), both in [−150°, 0] with power_coef 100, and a foot hinged at the ankle (z 0.1) in [−45°, 45°]
/// reaching from `heel` to `toe` metres along x, radius 0.06. `suffix` ends each name ("", "_left"); the foot is
/// added to the robot's observed feet.
inline void add_planar_leg(Robot& r, const std::string& suffix, double heel, double toe, double foot_power_coef) {
  const Eigen::Vector3d hip(0, 0, 1.05), knee(0, 0, 0.6), ankle(0, 0, 0.1), origin(0, 0, 0);
  const int thigh = static_cast<int>(r.bodies.size());
  const Geom thigh_geom = segment(hip, knee, 0.05), leg_geom = segment(knee, ankle, 0.04);
  const Geom foot_geom = segment(ankle + Eigen::Vector3d(heel, 0, 0), ankle + Eigen::Vector3d(toe, 0, 0), 0.06);
  r.bodies.push_back(planar_hinge(("thigh" + suffix).c_str(), 2, hip, origin, -150, 0, thigh_geom, 100));
  r.bodies.push_back(planar_hinge(("leg" + suffix).c_str(), thigh, knee, hip, -150, 0, leg_geom, 100));
  r.bodies.push_back(planar_hinge(("foot" + suffix).c_str(), thigh + 1, ankle, knee, -45, 45, foot_geom,
                                  foot_power_coef));
  r.feet.push_back(thigh + 2);
}

}  // namespace koop::envs::locomotor
