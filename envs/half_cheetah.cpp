#include "koop/envs/half_cheetah.hpp"

#include <cmath>

#include "koop/envs/locomotor_planar.hpp"

namespace koop::envs {

namespace {

using locomotor::Body;
using locomotor::Geom;
using locomotor::Joint;

constexpr double kRadius = 0.046;  // every capsule of half_cheetah.xml

/// A capsule given by centre, turn about y and half-length (the importer keeps the COM at the body origin).
Geom capsule(double x, double z, double angle, double half_length) {
  Geom g;
  g.kind = Geom::Kind::Capsule;
  g.a = {x, 0, z};
  g.radius = kRadius;
  g.axis = Eigen::Vector3d::UnitY();
  g.angle = angle;
  g.half_length = half_length;
  return g;
}

/// A limb: a hinge about y at `origin` in its parent, its range, one capsule and its power coefficient.
Body limb(const char* name, int parent, double x, double z, double lower, double upper, Geom geom, double coef,
          double mass_override = 0) {
  Body b;
  b.name = name;
  b.parent = parent;
  b.joint = Joint::Revolute;
  b.origin = {x, 0, z};
  b.axis = Eigen::Vector3d::UnitY();
  b.limited = true;
  b.lower = lower;
  b.upper = upper;
  b.geoms = {geom};
  b.mass_override = mass_override;
  b.power_coef = coef;
  b.far_side = name[0] == 'b';  // the back limbs, drawn darker
  return b;
}

/// half_cheetah.xml as pybullet reads it, with HalfCheetah.robot_specific_reset's power coefficients.
locomotor::Robot cheetah() {
  // The spine and the head; the torso's root joints 0.7 m up.
  locomotor::Robot r = locomotor::planar_robot(
      "HalfCheetah", 0.9, {locomotor::segment({-0.5, 0, 0}, {0.5, 0, 0}, kRadius), capsule(0.6, 0.1, 0.87, 0.15)}, 0.7);

  r.bodies.push_back(limb("bthigh", 2, -0.5, 0, -0.52, 1.05, capsule(0.1, -0.13, -3.8, 0.145), 120));
  r.bodies.push_back(limb("bshin", 3, 0.16, -0.25, -0.785, 0.785, capsule(-0.14, -0.07, -2.03, 0.15), 90));
  r.bodies.push_back(limb("bfoot", 4, -0.28, -0.14, -0.4, 0.785, capsule(0.03, -0.097, -0.27, 0.094), 60, 10));
  r.bodies.push_back(limb("fthigh", 2, 0.5, 0, -1.5, 0.8, capsule(-0.07, -0.12, 0.52, 0.133), 140));
  r.bodies.push_back(limb("fshin", 6, -0.14, -0.24, -1.2, 1.1, capsule(0.065, -0.09, -0.6, 0.106), 60));
  r.bodies.push_back(limb("ffoot", 7, 0.13, -0.18, -3.1, -0.3, capsule(0.045, -0.07, -0.6, 0.07), 30, 10));
  r.feet = {8, 7, 6, 5, 4, 3};  // ffoot, fshin, fthigh, bfoot, bshin, bthigh
  return r;
}

}  // namespace

HalfCheetah::HalfCheetah(const HalfCheetahDef& def)
    : Locomotor("HalfCheetah", cheetah(), def.max_episode_steps, /*terminate_when_dead=*/false, View::Side) {}

double HalfCheetah::alive_bonus(double, double pitch, const Eigen::VectorXd& c) const {
  // Contacts in foot order: thighs and shins (1, 2, 4, 5) may not touch; the feet (0, 3) may.
  const bool knees_clear = c[1] == 0 && c[2] == 0 && c[4] == 0 && c[5] == 0;
  return std::abs(pitch) < 1.0 && knees_clear ? 1.0 : -1.0;
}

}  // namespace koop::envs
