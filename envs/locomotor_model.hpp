#pragma once
// A walking robot described the way pybullet's MJCF importer sees it, without Bullet types:
// bodies made of capsules and spheres, each hanging on one joint from its parent. locomotor_world.cpp turns it into
// a btMultiBody; half_cheetah.cpp and ant.cpp write the two robots down.

#include "koop/core/eigen.hpp"

#include <string>
#include <vector>

namespace koop::envs::locomotor {

/// One collision and mass shape of a body, in the body's frame.
struct Geom {
  enum class Kind {
    FromTo,   ///< capsule between `a` and `b`; the body's centre of mass moves to the segment's middle
    Capsule,  ///< capsule centred at `a`, along z turned by `angle` about `axis`, half-length `half_length`
    Sphere,   ///< sphere centred at `a`
  };
  Kind kind = Kind::Sphere;
  Eigen::Vector3d a = Eigen::Vector3d::Zero(), b = Eigen::Vector3d::Zero();
  double radius = 0;
  Eigen::Vector3d axis = Eigen::Vector3d::UnitY();
  double angle = 0;
  double half_length = 0;
};

/// How a body hangs on its parent.
enum class Joint { Fixed, Revolute, Prismatic };

/// A body: its joint to the parent (at the body's origin), its shapes, and the importer's mass rules.
struct Body {
  std::string name;
  int parent = -1;                                        ///< index into Robot::bodies; −1 = the base
  Joint joint = Joint::Fixed;
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();      ///< the body's origin in the parent body's frame
  Eigen::Vector3d axis = Eigen::Vector3d::UnitY();       ///< joint axis (normalised when built)
  bool limited = false;
  double lower = 0, upper = 0;                            ///< joint range (rad or m) when limited
  std::vector<Geom> geoms;                                ///< none: a massless dummy carrying a root joint
  double mass_override = 0;                               ///< > 0: an `<inertial mass=...>` replaces density 1000
  double power_coef = 0;                                  ///< > 0: actuated, torque = power·power_coef·clip(a)
  bool far_side = false;                                  ///< a planar robot's limb behind the others (drawn darker)
};

/// A whole robot.
struct Robot {
  std::string name;
  bool floating_base = false;               ///< true: the base is `base` and moves freely; false: world-fixed
  Body base;                                ///< the base's shapes and world origin (floating) or nothing (fixed)
  std::vector<Body> bodies;                 ///< in file order, each after its parent
  int torso = -1;                           ///< the body whose pose the observation reports; −1 = the base
  std::vector<int> feet;                    ///< bodies whose floor contact is observed, in observation order
  double power = 1;                         ///< the robot's torque scale
  double friction = 0.8;                    ///< lateral friction of every robot shape
};

}  // namespace koop::envs::locomotor
