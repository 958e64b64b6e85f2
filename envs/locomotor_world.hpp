#pragma once
// The Bullet side of the 3D walkers (internal to envs/): one btMultiBody built from a locomotor::Robot on a floor
// plane, stepped as pybullet's stadium scene steps it, with the kinematics and floor contacts
// the observation needs. locomotor.cpp turns it into observations and rewards.

#include <btBulletDynamicsCommon.h>
#include <BulletDynamics/Featherstone/btMultiBody.h>
#include <BulletDynamics/Featherstone/btMultiBodyConstraintSolver.h>
#include <BulletDynamics/Featherstone/btMultiBodyDynamicsWorld.h>
#include <BulletDynamics/Featherstone/btMultiBodyJointLimitConstraint.h>
#include <BulletDynamics/Featherstone/btMultiBodyLinkCollider.h>

#include <memory>
#include <vector>

#include "koop/envs/locomotor_model.hpp"

namespace koop::envs::locomotor {

inline constexpr double kDt = 0.0165;  // one env step: 4 substeps of 0.004125 s
inline constexpr int kSubsteps = 4;
inline constexpr double kGravity = 9.8;

/// A point fixed in one link (−1 = the base), in that link's centre-of-mass frame.
struct LinkPoint {
  int link = -1;
  btVector3 local{0, 0, 0};
};

class LocomotorWorld {
 public:
  /// Builds the robot at its rest pose (every joint at 0) on the floor.
  explicit LocomotorWorld(const Robot& robot);
  ~LocomotorWorld();
  LocomotorWorld(const LocomotorWorld&) = delete;
  LocomotorWorld& operator=(const LocomotorWorld&) = delete;

  /// The description it was built from.
  const Robot& robot() const { return robot_; }
  /// The multibody; link i is robot().bodies[i].
  btMultiBody& body() { return *body_; }
  /// The multibody, read-only.
  const btMultiBody& body() const { return *body_; }

  /// Mass (kg) of body i (−1 = the base), from the importer's rules.
  double mass(int i) const { return masses_[static_cast<std::size_t>(i + 1)]; }
  /// Principal inertia of body i (−1 = the base) about its centre of mass, from calculateLocalInertia.
  const btVector3& inertia(int i) const { return inertias_[static_cast<std::size_t>(i + 1)]; }
  /// Centre of mass of body i (−1 = the base) in its own frame.
  const btVector3& com(int i) const { return coms_[static_cast<std::size_t>(i + 1)]; }

  /// Adds `torques` (one per actuated body, in body order) and runs one env step: 4 substeps, the torques held.
  void step(const double* torques);
  /// Puts the robot back at its start: rest pose at the base origin, no motion, no forces, no cached contacts.
  void restart();
  /// Recomputes link poses and velocities after the joint state changed (step() does it too).
  void update_kinematics();

  /// World pose of link i's centre-of-mass frame (−1 = the base), as of the last update_kinematics().
  btTransform link_transform(int i) const;
  /// World linear velocity of link i's centre of mass (−1 = the base), as of the last update_kinematics().
  btVector3 link_velocity(int i) const;
  /// World angular velocity of link i (−1 = the base), as of the last update_kinematics().
  btVector3 link_angular_velocity(int i) const;
  /// Mean (x, y) over pybullet's "parts" (each body's centre of mass, each joint's dummy link, and the floor).
  btVector3 parts_centre() const;
  /// The parts the mean runs over, the floor left out.
  const std::vector<LinkPoint>& parts() const { return parts_; }

  /// True when body i (−1 = the base) had a floor contact point after the last step (any point of its manifolds,
  /// as pybullet's getContactPoints reports them).
  bool touches_floor(int i) const { return contact_[static_cast<std::size_t>(i + 1)] != 0; }

 private:
  void build_shapes(const Body& b, int index);
  void add_collider(int link, btCollisionShape* shape);
  void read_contacts();

  Robot robot_;
  btDefaultCollisionConfiguration config_;
  btCollisionDispatcher dispatcher_{&config_};
  btDbvtBroadphase broadphase_;
  btMultiBodyConstraintSolver solver_;
  btMultiBodyDynamicsWorld world_{&dispatcher_, &broadphase_, &solver_, &config_};
  btStaticPlaneShape floor_shape_{btVector3(0, 0, 1), 0};
  btCollisionObject floor_;
  std::vector<std::unique_ptr<btCollisionShape>> shapes_;        // children first, then their compounds
  std::vector<btCollisionShape*> link_shapes_;                   // per body + 1 (base first); null = no shape
  std::unique_ptr<btMultiBody> body_;
  std::vector<std::unique_ptr<btMultiBodyLinkCollider>> colliders_;
  std::vector<std::unique_ptr<btMultiBodyJointLimitConstraint>> limits_;
  std::vector<double> masses_;
  std::vector<btVector3> inertias_, coms_;
  std::vector<int> actuated_;                                    // link index per action entry
  std::vector<LinkPoint> parts_;
  std::vector<char> contact_;                                    // per body + 1 (base first)
  btVector3 base_origin_{0, 0, 0};
  // Scratch arrays kept so that steps and resets do not allocate.
  btAlignedObjectArray<btQuaternion> scratch_rotations_;
  btAlignedObjectArray<btVector3> scratch_positions_;
  std::vector<btVector3> omega_, vel_;                           // per link + 1, in each link's frame
};

}  // namespace koop::envs::locomotor
