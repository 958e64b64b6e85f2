#pragma once
// Internal to envs/ (includes Bullet): Bullet 3.24's deformable world with its one process-wide state taken out, so
// that a cloth episode depends only on its actions. Bullet shuffles the order in which it applies a cloth's
// self-collision impulses with a generator kept in a header-level static (btSoftBody.h's `seed`): shared by every
// cloth in the process, advanced by every episode before, raced on by threads. Replaying a checkpoint's actions then
// leaves the episode that was saved. This world steps as Bullet's does, with the same impulses (bit for bit in the
// same order), in an order shuffled by a generator of its own, reseeded with each world.

#include <btBulletDynamicsCommon.h>
// Bullet's deformable solver headers (btModifiedGramSchmidt copying btAlignedObjectArrays) trip GCC 12's
// -Wmaybe-uninitialized in their own code once inlined; the warning is about Bullet, not koop. The push only works
// where these are the first deformable includes of the file, so the files that include this skip the unity build.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <BulletSoftBody/btDeformableBodySolver.h>
#include <BulletSoftBody/btDeformableGravityForce.h>
#include <BulletSoftBody/btDeformableMassSpringForce.h>
#include <BulletSoftBody/btDeformableMultiBodyConstraintSolver.h>
#include <BulletSoftBody/btDeformableMultiBodyDynamicsWorld.h>
#include <BulletSoftBody/btSoftBodyHelpers.h>
#include <BulletSoftBody/btSoftBodyRigidBodyCollisionConfiguration.h>
#pragma GCC diagnostic pop

#include <cstdint>
#include <random>
#include <vector>

namespace koop::envs {

/// A `btDeformableMultiBodyDynamicsWorld` whose steps depend only on its own history.
class DeformableWorld final : public btDeformableMultiBodyDynamicsWorld {
 public:
  /// Bullet's world over the given parts; the repulsion order comes from `repulsion_seed`.
  DeformableWorld(btDispatcher* dispatcher, btBroadphaseInterface* broadphase,
                  btDeformableMultiBodyConstraintSolver* solver, btCollisionConfiguration* config,
                  btDeformableBodySolver* deformable_solver, std::uint32_t repulsion_seed = 243703);

 protected:
  /// Bullet 3.24's step, in its order, with koop's `apply_repulsion` and `resolve_crossings` for Bullet's own.
  void internalSingleStepSimulation(btScalar dt) override;

 private:
  /// Bullet's self-collision impulses (a spring on the depth if `spring`, friction) on one cloth's face-node
  /// contacts, in a shuffled order.
  void apply_repulsion(btSoftBody& cloth, btScalar dt, bool spring);
  /// Bullet's continuous self-collision pass (performGeometricCollisions): up to 5 rounds of finding the node-face
  /// crossings of the coming step and answering them with the contacts' impulses, without the spring.
  void resolve_crossings(btScalar dt);

  std::minstd_rand repulsion_order_;
  std::vector<int> order_;  // the contacts' order this step, kept to spare an allocation per step
};

}  // namespace koop::envs
