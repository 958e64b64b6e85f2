#include "koop/envs/deformable_world.hpp"

#include <algorithm>
#include <numeric>
#include <utility>

namespace koop::envs {

namespace {

// Bullet's OVERLAP_REDUCTION_FACTOR: a contact separating faster than this share of its depth per step is left alone,
// and the spring part of the impulse never pushes it apart faster than that.
constexpr btScalar kOverlapReduction = 0.1;
constexpr int kCrossingRounds = 5;  // Bullet's m_ccdIterations, which it never changes

/// The cross product of a face's edges from node 0, of positions or velocities (Bullet's face orientation terms).
template <class Field>
btVector3 face_cross(const btSoftBody::Face& face, Field field) {
  return (field(*face.m_n[1]) - field(*face.m_n[0])).cross(field(*face.m_n[2]) - field(*face.m_n[0]));
}

/// The face's point at barycentric weights `w`, of positions or velocities.
template <class Field>
btVector3 face_point(const btSoftBody::Face& face, const btVector3& w, Field field) {
  return field(*face.m_n[0]) * w.x() + field(*face.m_n[1]) * w.y() + field(*face.m_n[2]) * w.z();
}

}  // namespace

DeformableWorld::DeformableWorld(btDispatcher* dispatcher, btBroadphaseInterface* broadphase,
                                 btDeformableMultiBodyConstraintSolver* solver, btCollisionConfiguration* config,
                                 btDeformableBodySolver* deformable_solver, std::uint32_t repulsion_seed)
    : btDeformableMultiBodyDynamicsWorld(dispatcher, broadphase, solver, config, deformable_solver),
      repulsion_order_(repulsion_seed) {}

void DeformableWorld::internalSingleStepSimulation(btScalar dt) {
  // The calls of btDeformableMultiBodyDynamicsWorld::internalSingleStepSimulation in Bullet 3.24, in its order; the
  // two passes that draw Bullet's shared generator are koop's.
  if (m_internalPreTickCallback != nullptr) m_internalPreTickCallback(this, dt);
  reinitialize(dt);
  applyRigidBodyGravity(dt);
  predictUnconstraintMotion(dt);
  btCollisionWorld::performDiscreteCollisionDetection();
  btMultiBodyDynamicsWorld::calculateSimulationIslands();
  beforeSolverCallbacks(dt);
  solveConstraints(dt);
  afterSolverCallbacks(dt);
  performDeformableCollisionDetection();
  btSoftBodyArray& cloths = getSoftBodyArray();
  for (int i = 0; i < cloths.size(); ++i)
    if (cloths[i]->isActive()) apply_repulsion(*cloths[i], dt, /*spring=*/true);
  resolve_crossings(dt);
  integrateTransforms(dt);
  btDiscreteDynamicsWorld::updateActions(dt);
  updateActivationState(dt);
}

void DeformableWorld::resolve_crossings(btScalar dt) {
  btSoftBodyArray& cloths = getSoftBodyArray();
  const auto position = [](const btSoftBody::Node& n) { return n.m_x; };
  const auto predicted = [](const btSoftBody::Node& n) { return n.m_q; };
  const auto velocity = [](const btSoftBody::Node& n) { return n.m_v; };
  for (int i = 0; i < cloths.size(); ++i) {
    btSoftBody& c = *cloths[i];
    if (!c.isActive()) continue;
    c.updateFaceTree(/*use_velocity=*/true, /*margin=*/false);
    c.updateNodeTree(/*use_velocity=*/true, /*margin=*/false);
    for (int f = 0; f < c.m_faces.size(); ++f) c.m_faces[f].m_n0 = face_cross(c.m_faces[f], position);
  }
  for (int round = 0; round < kCrossingRounds; ++round) {
    for (int i = 0; i < cloths.size(); ++i) {
      btSoftBody& c = *cloths[i];
      if (!c.isActive()) continue;
      c.m_faceNodeContactsCCD.clear();
      for (int n = 0; n < c.m_nodes.size(); ++n) c.m_nodes[n].m_q = c.m_nodes[n].m_x + dt * c.m_nodes[n].m_v;
      for (int f = 0; f < c.m_faces.size(); ++f) {
        btSoftBody::Face& face = c.m_faces[f];
        face.m_n1 = face_cross(face, predicted);
        face.m_vn = face_cross(face, velocity) * dt * dt;
      }
    }
    for (int i = 0; i < cloths.size(); ++i)
      for (int j = i; j < cloths.size(); ++j)
        if (cloths[i]->isActive() && cloths[j]->isActive()) cloths[i]->geometricCollisionHandler(cloths[j]);
    int crossings = 0;
    for (int i = 0; i < cloths.size(); ++i)
      if (cloths[i]->isActive()) crossings += cloths[i]->m_faceNodeContactsCCD.size();
    if (crossings == 0) break;
    // Bullet answers the crossings with the impulses of the cloth's (non-continuous) face-node contacts.
    for (int i = 0; i < cloths.size(); ++i)
      if (cloths[i]->isActive()) apply_repulsion(*cloths[i], dt, /*spring=*/false);
  }
}

void DeformableWorld::apply_repulsion(btSoftBody& cloth, btScalar dt, bool spring) {
  // Sequential impulses favour the contacts handled first, so the order is shuffled each step, as Bullet does.
  order_.resize(static_cast<std::size_t>(cloth.m_faceNodeContacts.size()));
  std::iota(order_.begin(), order_.end(), 0);
  for (std::size_t i = order_.size(); i > 1; --i) std::swap(order_[i - 1], order_[repulsion_order_() % i]);

  const auto position = [](const btSoftBody::Node& n) { return n.m_x; };
  const auto velocity = [](const btSoftBody::Node& n) { return n.m_v; };
  for (int idx : order_) {
    const btSoftBody::DeformableFaceNodeContact& c = cloth.m_faceNodeContacts[idx];
    btSoftBody::Node& node = *c.m_node;
    btSoftBody::Face& face = *c.m_face;
    const btVector3& w = c.m_bary;
    const btVector3& normal = c.m_normal;

    const btScalar depth = std::max(btScalar(0), c.m_margin - normal.dot(node.m_x - face_point(face, w, position)));
    const btVector3 relative_v = node.m_v - face_point(face, w, velocity);
    const btScalar normal_v = relative_v.dot(normal);  // negative: closing
    if (normal_v > kOverlapReduction * depth / dt) continue;
    const btVector3 tangent_v = relative_v - normal_v * normal;

    const btScalar node_mass = node.m_im == 0 ? 0 : 1 / node.m_im;
    // A spring on the depth, capped at the speed that undoes a tenth of it per step; plus half the closing momentum.
    btScalar impulse = spring ? -std::min(cloth.m_repulsionStiffness * dt * depth,
                                          node_mass * (kOverlapReduction * depth / dt - normal_v))
                              : 0;
    if (normal_v < 0) impulse += btScalar(0.5) * node_mass * normal_v;

    const bool face_pinned = (face.m_n[0]->m_constrained | face.m_n[1]->m_constrained | face.m_n[2]->m_constrained) > 0;
    const bool node_pinned = node.m_constrained > 0;
    // The impulse shared between the node and the face's three nodes; doubled when one side cannot move.
    const auto shared = [&](btScalar j) {
      const btScalar s = 2 * j / (1 + w.length2());
      return face_pinned || node_pinned ? 2 * s : s;
    };
    const btScalar normal_impulse = shared(impulse);
    // Bullet scales the face nodes' normal change by the node's inverse mass (the friction below by their own).
    if (!face_pinned)
      for (int j = 0; j < 3; ++j) face.m_n[j]->m_v += w[j] * normal * normal_impulse * node.m_im;
    if (!node_pinned) node.m_v -= normal_impulse * node.m_im * normal;

    // Coulomb friction on the tangential slip, bounded by what the normal impulse allows.
    const btScalar slip = tangent_v.safeNorm();
    if (slip <= SIMD_EPSILON) continue;
    const btScalar normal_dv = -2 * impulse * node.m_im;
    const btScalar slip_after = std::max(1 - c.m_friction * normal_dv / (slip + SIMD_EPSILON), btScalar(0)) * slip;
    const btScalar friction_impulse = shared(btScalar(0.5) * node_mass * (slip - slip_after));
    const btVector3 tangent = tangent_v / slip;
    if (!face_pinned)
      for (int j = 0; j < 3; ++j) face.m_n[j]->m_v += w[j] * tangent * friction_impulse * face.m_n[j]->m_im;
    if (!node_pinned) node.m_v -= friction_impulse * node.m_im * tangent;
  }
}

}  // namespace koop::envs
