#include "koop/envs/inverted_pendulum.hpp"

#include <btBulletDynamicsCommon.h>
#include <BulletDynamics/Featherstone/btMultiBody.h>
#include <BulletDynamics/Featherstone/btMultiBodyConstraintSolver.h>
#include <BulletDynamics/Featherstone/btMultiBodyDynamicsWorld.h>
#include <BulletDynamics/Featherstone/btMultiBodyJointLimitConstraint.h>
#include <BulletDynamics/Featherstone/btMultiBodyLinkCollider.h>
#include <BulletCollision/CollisionShapes/btMultiSphereShape.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "koop/envs/bullet_settings.hpp"

namespace koop::envs {

namespace {

// Model facts (pybullet_envs' inverted_pendulum.xml): masses come from density 1000 times the capsule volumes, inertias from
// Bullet's own estimate for the same collision shapes, as pybullet's importer computes them.
constexpr double kDensity = 1000;
constexpr double kCartRadius = 0.1, kCartHalfLength = 0.1;
constexpr double kPoleRadius = 0.049;
const btVector3 kPoleTip(0.001, 0, 0.6);  // the pole's fromto end, from the hinge
constexpr double kSliderRange = 1.0;
constexpr double kForceScale = 100;
constexpr double kDt = 0.0165;
constexpr double kGravity = 9.8;
constexpr double kMargin = 0.001;         // the importer's default collision margin
constexpr double kRunawaySpeed = 1e3;     // far beyond anything 100 N can reach within the slider's range

double capsule_volume(double r, double segment) {
  return 4.0 / 3.0 * std::numbers::pi * r * r * r + std::numbers::pi * r * r * segment;
}

EnvSpec cart_pole_spec(const InvertedPendulumDef& d) {
  EnvSpec s;
  s.name = d.swingup ? "InvertedPendulumSwingup" : "InvertedPendulum";
  s.obs_dim = 5;
  s.act_dim = 1;
  s.obs_high = constant_bounds(5, INFINITY);
  s.obs_low = -s.obs_high;
  s.act_low = constant_bounds(1, -1);
  s.act_high = constant_bounds(1, 1);
  s.max_episode_steps = d.max_episode_steps;
  s.dt = kDt;
  return s;
}

}  // namespace

/// The Bullet objects of one cart-pole, in construction order (each needs the ones before it).
struct InvertedPendulum::Bullet {
  btDefaultCollisionConfiguration config;
  btCollisionDispatcher dispatcher{&config};
  btDbvtBroadphase broadphase;
  btMultiBodyConstraintSolver solver;
  btMultiBodyDynamicsWorld world{&dispatcher, &broadphase, &solver, &config};
  btCapsuleShapeZ cart_capsule{kCartRadius, 2 * kCartHalfLength};
  btCompoundShape cart_shape;
  std::unique_ptr<btMultiSphereShape> pole_spheres;
  btCompoundShape pole_shape;
  std::unique_ptr<btMultiBody> body;
  std::unique_ptr<btMultiBodyLinkCollider> cart_collider, pole_collider;
  std::unique_ptr<btMultiBodyJointLimitConstraint> slider_limit;
  btAlignedObjectArray<btQuaternion> scratch_rotations;  // kept so that resets do not allocate
  btAlignedObjectArray<btVector3> scratch_positions;
  double cart_mass = 0, pole_mass = 0, pole_inertia = 0;

  Bullet() {
    // Cart: a capsule along x (the MJCF turns a z capsule by 90° about y), COM at the slider.
    cart_capsule.setMargin(kMargin);
    cart_shape.addChildShape(btTransform(btQuaternion(btVector3(0, 1, 0), std::numbers::pi / 2)), &cart_capsule);
    cart_mass = kDensity * capsule_volume(kCartRadius, 2 * kCartHalfLength);
    btVector3 cart_inertia;
    cart_shape.calculateLocalInertia(cart_mass, cart_inertia);

    // Pole: two spheres joined along the fromto segment, COM at its midpoint.
    const btVector3 ends[2] = {btVector3(0, 0, 0), kPoleTip};
    const btScalar radii[2] = {kPoleRadius, kPoleRadius};
    pole_spheres = std::make_unique<btMultiSphereShape>(ends, radii, 2);
    pole_spheres->setMargin(kMargin);
    const btVector3 pole_com = kPoleTip * 0.5;
    pole_shape.addChildShape(btTransform(btQuaternion::getIdentity(), -pole_com), pole_spheres.get());
    pole_mass = kDensity * capsule_volume(kPoleRadius, kPoleTip.length());
    btVector3 inertia;
    pole_shape.calculateLocalInertia(pole_mass, inertia);
    pole_inertia = inertia.y();

    // A world-fixed base, the slider along x, the hinge about y.
    body = std::make_unique<btMultiBody>(2, 0, btVector3(0, 0, 0), /*fixedBase=*/true, /*canSleep=*/false);
    const btVector3 zero(0, 0, 0);
    body->setupPrismatic(0, cart_mass, cart_inertia, -1, btQuaternion::getIdentity(), btVector3(1, 0, 0), zero, zero,
                         true);
    body->setupRevolute(1, pole_mass, inertia, 0, btQuaternion::getIdentity(), btVector3(0, 1, 0), zero, pole_com,
                        true);
    body->finalizeMultiDof();
    world.addMultiBody(body.get());

    // Colliders that collide with nothing (every geom has contype 0). They are still needed: Bullet hands
    // multibody constraints to its solver per simulation island, and islands are made of colliders.
    cart_collider = std::make_unique<btMultiBodyLinkCollider>(body.get(), 0);
    pole_collider = std::make_unique<btMultiBodyLinkCollider>(body.get(), 1);
    cart_collider->setCollisionShape(&cart_shape);
    pole_collider->setCollisionShape(&pole_shape);
    for (btMultiBodyLinkCollider* c : {cart_collider.get(), pole_collider.get()}) {
      world.addCollisionObject(c, /*group=*/1, /*mask=*/0);
    }
    body->getLink(0).m_collider = cart_collider.get();
    body->getLink(1).m_collider = pole_collider.get();
    update_colliders();

    slider_limit = std::make_unique<btMultiBodyJointLimitConstraint>(body.get(), 0, -kSliderRange, kSliderRange);
    world.addMultiBodyConstraint(slider_limit.get());

    world.setGravity(btVector3(0, 0, -kGravity));
    use_pybullet_solver(world.getSolverInfo());
  }

  /// Moves the colliders to the links' poses (after the joint state was set directly).
  void update_colliders() { body->updateCollisionObjectWorldTransforms(scratch_rotations, scratch_positions); }

  ~Bullet() {
    world.removeMultiBodyConstraint(slider_limit.get());
    world.removeCollisionObject(pole_collider.get());
    world.removeCollisionObject(cart_collider.get());
    world.removeMultiBody(body.get());
  }

  void step(double force) {
    body->addJointTorque(0, force);
    world.stepSimulation(kDt, 1, kDt);
  }
};

InvertedPendulum::InvertedPendulum(const InvertedPendulumDef& def)
    : Env(cart_pole_spec(def)), def_(def), bullet_(std::make_unique<Bullet>()) {}

InvertedPendulum::~InvertedPendulum() = default;

InvertedPendulum::State InvertedPendulum::state() const {
  const btMultiBody& b = *bullet_->body;
  return {b.getJointPos(0), b.getJointVel(0), b.getJointPos(1), b.getJointVel(1)};
}

void InvertedPendulum::set_state(const State& s) {
  btMultiBody& b = *bullet_->body;
  b.setJointPos(0, s.x);
  b.setJointVel(0, s.x_dot);
  b.setJointPos(1, s.theta);
  b.setJointVel(1, s.theta_dot);
  b.clearForcesAndTorques();
  if (std::isfinite(s.x) && std::isfinite(s.theta)) bullet_->update_colliders();
}

double InvertedPendulum::cart_mass() const { return bullet_->cart_mass; }
double InvertedPendulum::pole_mass() const { return bullet_->pole_mass; }
double InvertedPendulum::pole_inertia() const { return bullet_->pole_inertia; }

void InvertedPendulum::on_reset(Eigen::Ref<Eigen::VectorXd> obs) {
  const double u = rng().uniform(-0.1, 0.1);
  set_state({0, 0, def_.swingup ? 3.1415 + u : u, 0});
  observe(obs);
}

namespace {

/// False for a non-finite or runaway state.
bool sane(const InvertedPendulum::State& s) {
  return std::abs(s.x_dot) < kRunawaySpeed && std::abs(s.theta_dot) < kRunawaySpeed && std::isfinite(s.x) &&
         std::isfinite(s.theta);
}

}  // namespace

Env::Transition InvertedPendulum::on_step(const Eigen::VectorXd& action, Eigen::Ref<Eigen::VectorXd> obs) {
  Transition t;
  // A state that is already broken is not handed to Bullet again.
  if (!sane(state())) {
    t.physics_error = true;
    observe(obs);
    return t;
  }
  bullet_->step(kForceScale * action[0]);
  const State s = state();
  t.physics_error = !sane(s);
  if (def_.swingup) {
    t.reward = std::cos(s.theta);
  } else {
    t.reward = 1.0;
    t.terminated = std::abs(s.theta) > 0.2;
  }
  observe(obs);
  return t;
}

void InvertedPendulum::step_physics_only(const Eigen::Ref<const Eigen::VectorXd>& action) {
  bullet_->step(kForceScale * action[0]);
}

void InvertedPendulum::observe(Eigen::Ref<Eigen::VectorXd> obs) const {
  const State s = state();
  obs << s.x, s.x_dot, std::cos(s.theta), std::sin(s.theta), s.theta_dot;
}

Scene InvertedPendulum::scene() const {
  const State s = state();
  Scene sc;
  sc.camera = {-1.6, 1.6, -0.9, 0.9};
  const double rail = kSliderRange + kCartRadius;
  sc.shapes.push_back(Line{{{-rail, 0}, {rail, 0}}, {0.3, 0.3, 0.7, 1}, 0.04});
  const Colour cart_colour{0.7, 0.7, 0, 1}, pole_colour{0, 0.7, 0.7, 1}, edge{0.2, 0.2, 0.2, 1};
  // The cart capsule seen from the side: a box with round ends.
  const double x = s.x, r = kCartRadius, h = kCartHalfLength;
  sc.shapes.push_back(Polygon{{{x - h, -r}, {x + h, -r}, {x + h, r}, {x - h, r}}, cart_colour});
  sc.shapes.push_back(Circle{{x - h, 0}, r, cart_colour});
  sc.shapes.push_back(Circle{{x + h, 0}, r, cart_colour});
  // The pole turns about +y: its tip (tx, tz) rotates to (tx cos θ + tz sin θ, −tx sin θ + tz cos θ).
  const double c = std::cos(s.theta), sn = std::sin(s.theta);
  const double tx = kPoleTip.x() * c + kPoleTip.z() * sn, tz = -kPoleTip.x() * sn + kPoleTip.z() * c;
  sc.shapes.push_back(Line{{{x, 0}, {x + tx, tz}}, pole_colour, 2 * kPoleRadius});
  sc.shapes.push_back(Circle{{x + tx, tz}, kPoleRadius, pole_colour});
  sc.shapes.push_back(Circle{{x, 0}, 0.02, edge});
  return sc;
}

}  // namespace koop::envs
