#include "koop/envs/locomotor_world.hpp"

#include <BulletCollision/CollisionShapes/btMultiSphereShape.h>

#include <numbers>

#include "koop/envs/bullet_settings.hpp"
#include "koop/envs/env.hpp"

namespace koop::envs::locomotor {

namespace {

constexpr double kDensity = 1000;   // the importer's hard-coded density (kg/m³)
constexpr double kMargin = 0.001;   // the importer's default collision margin
constexpr double kFloorFriction = 0.8, kFloorRestitution = 0.5;
constexpr int kRobotGroup = 1, kFloorGroup = 2;  // robot shapes meet the floor, never each other

double capsule_volume(double r, double segment) {
  return 4.0 / 3.0 * std::numbers::pi * r * r * r + std::numbers::pi * r * r * segment;
}

double geom_volume(const Geom& g) {
  switch (g.kind) {
    case Geom::Kind::FromTo: return capsule_volume(g.radius, (g.b - g.a).norm());
    case Geom::Kind::Capsule: return capsule_volume(g.radius, 2 * g.half_length);
    case Geom::Kind::Sphere: return 4.0 / 3.0 * std::numbers::pi * g.radius * g.radius * g.radius;
  }
  return 0;
}

bool is_identity(const btTransform& t) {
  return t.getOrigin().length2() == 0 && t.getBasis() == btMatrix3x3::getIdentity();
}

}  // namespace

LocomotorWorld::LocomotorWorld(const Robot& robot) : robot_(robot) {
  const int n = static_cast<int>(robot_.bodies.size());
  masses_.assign(static_cast<std::size_t>(n + 1), 0.0);
  inertias_.assign(static_cast<std::size_t>(n + 1), btVector3(0, 0, 0));
  coms_.assign(static_cast<std::size_t>(n + 1), btVector3(0, 0, 0));
  link_shapes_.assign(static_cast<std::size_t>(n + 1), nullptr);
  contact_.assign(static_cast<std::size_t>(n + 1), 0);
  omega_.assign(static_cast<std::size_t>(n + 1), btVector3(0, 0, 0));
  vel_.assign(static_cast<std::size_t>(n + 1), btVector3(0, 0, 0));

  if (robot_.floating_base) build_shapes(robot_.base, -1);
  for (int i = 0; i < n; ++i) {
    const Body& b = robot_.bodies[static_cast<std::size_t>(i)];
    if (b.parent < -1 || b.parent >= i) throw EnvError(robot_.name + ": body '" + b.name + "' comes before its parent");
    build_shapes(b, i);
  }

  base_origin_ = robot_.floating_base ? bt(robot_.base.origin) : btVector3(0, 0, 0);
  body_ = std::make_unique<btMultiBody>(n, mass(-1), inertia(-1), !robot_.floating_base, /*canSleep=*/false);
  body_->setBasePos(base_origin_);
  for (int i = 0; i < n; ++i) {
    const Body& b = robot_.bodies[static_cast<std::size_t>(i)];
    // Featherstone link frames sit at the centres of mass: offsets go from the parent's COM to this body's origin
    // (the joint pivot) and from there to this body's COM. Inertial frames are never rotated (§2.3).
    const btVector3 parent_com_to_pivot = bt(b.origin) - com(b.parent), pivot_to_com = com(i);
    const btQuaternion same = btQuaternion::getIdentity();
    const btVector3 axis = bt(b.axis.normalized());
    switch (b.joint) {
      case Joint::Fixed:
        body_->setupFixed(i, mass(i), inertia(i), b.parent, same, parent_com_to_pivot, pivot_to_com);
        break;
      case Joint::Revolute:
        body_->setupRevolute(i, mass(i), inertia(i), b.parent, same, axis, parent_com_to_pivot, pivot_to_com, true);
        break;
      case Joint::Prismatic:
        body_->setupPrismatic(i, mass(i), inertia(i), b.parent, same, axis, parent_com_to_pivot, pivot_to_com, true);
        break;
    }
    if (b.power_coef > 0) actuated_.push_back(i);
  }
  body_->finalizeMultiDof();
  world_.addMultiBody(body_.get());

  for (int i = -1; i < n; ++i)
    if (btCollisionShape* s = link_shapes_[static_cast<std::size_t>(i + 1)]) add_collider(i, s);
  floor_.setCollisionShape(&floor_shape_);
  floor_.setFriction(kFloorFriction);
  floor_.setRestitution(kFloorRestitution);
  world_.addCollisionObject(&floor_, kFloorGroup, kRobotGroup);

  for (int i = 0; i < n; ++i) {
    const Body& b = robot_.bodies[static_cast<std::size_t>(i)];
    if (b.joint == Joint::Fixed || !b.limited) continue;
    limits_.push_back(std::make_unique<btMultiBodyJointLimitConstraint>(body_.get(), i, b.lower, b.upper));
    world_.addMultiBodyConstraint(limits_.back().get());
  }

  // pybullet's "parts": every body's centre of mass and, for each joint, the zero-mass dummy link at its pivot.
  if (robot_.floating_base) parts_.push_back({-1, btVector3(0, 0, 0)});
  for (int i = 0; i < n; ++i) {
    if (robot_.bodies[static_cast<std::size_t>(i)].joint != Joint::Fixed) parts_.push_back({i, -com(i)});
    if (mass(i) > 0) parts_.push_back({i, btVector3(0, 0, 0)});
  }

  world_.setGravity(btVector3(0, 0, -kGravity));
  use_pybullet_solver(world_.getSolverInfo());

  // One collision pass creates every robot–floor pair and its contact cache now, in a fixed order, so that a used
  // world and a fresh one hold the same structures after restart() (an episode then depends only on its seed).
  restart();
  world_.performDiscreteCollisionDetection();
  restart();
}

LocomotorWorld::~LocomotorWorld() {
  for (auto& l : limits_) world_.removeMultiBodyConstraint(l.get());
  for (auto& c : colliders_) world_.removeCollisionObject(c.get());
  world_.removeCollisionObject(&floor_);
  world_.removeMultiBody(body_.get());
}

void LocomotorWorld::build_shapes(const Body& b, int index) {
  const auto slot = static_cast<std::size_t>(index + 1);
  if (b.geoms.empty()) return;  // a massless dummy
  double volume = 0;
  btVector3 com(0, 0, 0);
  for (const Geom& g : b.geoms) {
    volume += geom_volume(g);
    if (g.kind == Geom::Kind::FromTo) com = bt(0.5 * (g.a + g.b));  // only fromto capsules shift the inertial frame
  }
  if (b.mass_override > 0) com = btVector3(0, 0, 0);  // an <inertial> without pos sits at the body origin
  masses_[slot] = b.mass_override > 0 ? b.mass_override : kDensity * volume;
  coms_[slot] = com;

  auto compound = std::make_unique<btCompoundShape>(/*enableDynamicAabbTree=*/false);  // two children at most
  btCollisionShape* only_child = nullptr;
  for (const Geom& g : b.geoms) {
    btTransform frame = btTransform::getIdentity();
    std::unique_ptr<btCollisionShape> shape;
    if (g.kind == Geom::Kind::FromTo) {
      const btVector3 ends[2] = {bt(g.a), bt(g.b)};
      const btScalar radii[2] = {g.radius, g.radius};
      shape = std::make_unique<btMultiSphereShape>(ends, radii, 2);
    } else if (g.kind == Geom::Kind::Capsule) {
      shape = std::make_unique<btCapsuleShapeZ>(g.radius, 2 * g.half_length);
      frame = btTransform(btQuaternion(bt(g.axis.normalized()), g.angle), bt(g.a));
    } else {
      shape = std::make_unique<btSphereShape>(g.radius);
      frame.setOrigin(bt(g.a));
    }
    shape->setMargin(kMargin);
    frame.setOrigin(frame.getOrigin() - com);  // child frame = inverse(inertial frame) × geom frame
    compound->addChildShape(frame, shape.get());
    only_child = b.geoms.size() == 1 && is_identity(frame) ? shape.get() : nullptr;
    shapes_.push_back(std::move(shape));
  }
  // The importer asks the compound for the inertia (box of its bounds), or the single child at identity.
  btCollisionShape* inertia_shape = only_child ? only_child : compound.get();
  inertia_shape->calculateLocalInertia(masses_[slot], inertias_[slot]);
  link_shapes_[slot] = inertia_shape;
  shapes_.push_back(std::move(compound));
  // A single off-centre capsule collides as the same capsule written as two spheres in the link's frame: the same
  // surface without a compound's per-pair bookkeeping.
  if (b.geoms.size() == 1 && !only_child && b.geoms[0].kind != Geom::Kind::Sphere) {
    const Geom& g = b.geoms[0];
    btVector3 ends[2] = {bt(g.a) - com, bt(g.b) - com};
    if (g.kind == Geom::Kind::Capsule) {
      const btVector3 along = btMatrix3x3(btQuaternion(bt(g.axis.normalized()), g.angle)) * btVector3(0, 0, 1);
      ends[0] = bt(g.a) - com - g.half_length * along;
      ends[1] = bt(g.a) - com + g.half_length * along;
    }
    const btScalar radii[2] = {g.radius, g.radius};
    auto direct = std::make_unique<btMultiSphereShape>(ends, radii, 2);
    direct->setMargin(kMargin);
    link_shapes_[slot] = direct.get();
    shapes_.push_back(std::move(direct));
  }
}

void LocomotorWorld::add_collider(int link, btCollisionShape* shape) {
  auto c = std::make_unique<btMultiBodyLinkCollider>(body_.get(), link);
  c->setCollisionShape(shape);
  c->setFriction(robot_.friction);
  c->setRestitution(0);
  world_.addCollisionObject(c.get(), kRobotGroup, kFloorGroup);
  if (link < 0)
    body_->setBaseCollider(c.get());
  else
    body_->getLink(link).m_collider = c.get();
  colliders_.push_back(std::move(c));
}

void LocomotorWorld::restart() {
  body_->setBasePos(base_origin_);
  body_->setWorldToBaseRot(btQuaternion::getIdentity());
  body_->setBaseVel(btVector3(0, 0, 0));
  body_->setBaseOmega(btVector3(0, 0, 0));
  for (int i = 0; i < body_->getNumLinks(); ++i) {
    if (robot_.bodies[static_cast<std::size_t>(i)].joint == Joint::Fixed) continue;
    body_->setJointPos(i, 0);
    body_->setJointVel(i, 0);
  }
  body_->clearForcesAndTorques();
  body_->clearConstraintForces();
  // Cached contact points carry warm-start impulses from the last episode: drop them, keep the caches themselves.
  for (int m = 0; m < dispatcher_.getNumManifolds(); ++m) dispatcher_.getManifoldByIndexInternal(m)->clearManifold();
  std::fill(contact_.begin(), contact_.end(), 0);
  update_kinematics();
}

void LocomotorWorld::update_kinematics() {
  body_->updateCollisionObjectWorldTransforms(scratch_rotations_, scratch_positions_);
  body_->forwardKinematics(scratch_rotations_, scratch_positions_);
  body_->compTreeLinkVelocities(omega_.data(), vel_.data());
}

void LocomotorWorld::step(const double* torques) {
  for (std::size_t k = 0; k < actuated_.size(); ++k) body_->addJointTorque(actuated_[k], torques[k]);
  world_.stepSimulation(kDt, kSubsteps, kDt / kSubsteps);
  read_contacts();
  body_->forwardKinematics(scratch_rotations_, scratch_positions_);
  body_->compTreeLinkVelocities(omega_.data(), vel_.data());
}

void LocomotorWorld::read_contacts() {
  std::fill(contact_.begin(), contact_.end(), 0);
  for (int m = 0; m < dispatcher_.getNumManifolds(); ++m) {
    const btPersistentManifold* pm = dispatcher_.getManifoldByIndexInternal(m);
    if (pm->getNumContacts() == 0) continue;
    const btCollisionObject* other = pm->getBody0() == &floor_ ? pm->getBody1()
                                     : pm->getBody1() == &floor_ ? pm->getBody0()
                                                                 : nullptr;
    if (const btMultiBodyLinkCollider* c = other ? btMultiBodyLinkCollider::upcast(other) : nullptr)
      contact_[static_cast<std::size_t>(c->m_link + 1)] = 1;
  }
}

btTransform LocomotorWorld::link_transform(int i) const {
  return i < 0 ? body_->getBaseWorldTransform() : body_->getLink(i).m_cachedWorldTransform;
}

btVector3 LocomotorWorld::link_velocity(int i) const {
  return link_transform(i).getBasis() * vel_[static_cast<std::size_t>(i + 1)];
}

btVector3 LocomotorWorld::link_angular_velocity(int i) const {
  return link_transform(i).getBasis() * omega_[static_cast<std::size_t>(i + 1)];
}

btVector3 LocomotorWorld::parts_centre() const {
  btVector3 sum(0, 0, 0);
  for (const LinkPoint& p : parts_) sum += link_transform(p.link) * p.local;
  // The floor joins the parts after the first reset (as in pybullet_envs' WalkerBase) and sits at the origin.
  const double count = static_cast<double>(parts_.size() + 1);
  return btVector3(sum.x() / count, sum.y() / count, 0);
}

}  // namespace koop::envs::locomotor
