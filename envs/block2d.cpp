#include "koop/envs/block2d.hpp"

#include <btBulletDynamicsCommon.h>
#include <BulletDynamics/Featherstone/btMultiBody.h>
#include <BulletDynamics/Featherstone/btMultiBodyConstraintSolver.h>
#include <BulletDynamics/Featherstone/btMultiBodyDynamicsWorld.h>
#include <BulletDynamics/Featherstone/btMultiBodyJointLimitConstraint.h>
#include <BulletDynamics/Featherstone/btMultiBodyLinkCollider.h>

#include <array>
#include <cmath>

#include "koop/envs/bullet_settings.hpp"

namespace koop::envs {

namespace {

using BM = Block2DModel;  // a name of its own: the unity build joins every env file into one unit

constexpr double kBoxMargin = 0.001;          // the importer's collision margin, inside a box's half-extents
constexpr double kFrameHalf = 0.001;          // the x slide's own tiny box (framex)
constexpr double kBlockRunawaySpeed = 1e3;    // far beyond what 10 N gives a 1 kg block in an episode
constexpr double kSlideX[2] = {0, 1.0}, kSlideY[2] = {-1.0, 0.5};
// Collision groups as pybullet's OR filter resolves the MJCF's contype/conaffinity: the block meets the walls and
// nothing else (not the floor, which it is filtered from and which is therefore left out, nor the x slide's frame).
constexpr int kBlockGroup = 1, kWallGroup = 2;

struct Wall {
  double x, y, half_x, half_y;
};
// fl1 and fl2 flank the slot (x in [0.35, 0.45], y in [−0.15, −0.05]); fl3 closes it at x = 0.45.
constexpr Wall kWalls[3] = {{0.4, 0.05, 0.05, 0.1}, {0.4, -0.25, 0.05, 0.1}, {0.5, -0.10, 0.05, 0.25}};

EnvSpec block_spec(const Block2DDef& d) {
  EnvSpec s;
  s.name = "Block2D";
  s.obs_dim = 4;
  s.act_dim = 2;
  s.obs_high = constant_bounds(4, INFINITY);
  s.obs_low = -s.obs_high;
  s.act_low = constant_bounds(2, -1);
  s.act_high = constant_bounds(2, 1);
  s.max_episode_steps = d.max_episode_steps;
  s.dt = BM::kDt;
  return s;
}

}  // namespace

/// The Bullet objects of one task, in construction order (each needs the ones before it).
struct Block2D::Bullet {
  btDefaultCollisionConfiguration config;
  btCollisionDispatcher dispatcher{&config};
  btDbvtBroadphase broadphase;
  btMultiBodyConstraintSolver solver;
  btMultiBodyDynamicsWorld world{&dispatcher, &broadphase, &solver, &config};
  btBoxShape block_shape{btVector3(BM::kHalfX, BM::kHalfY, BM::kHalfZ)};
  btBoxShape frame_shape{btVector3(kFrameHalf, kFrameHalf, kFrameHalf)};
  std::array<btBoxShape, 3> wall_shapes{btBoxShape(btVector3(kWalls[0].half_x, kWalls[0].half_y, BM::kHalfZ)),
                                        btBoxShape(btVector3(kWalls[1].half_x, kWalls[1].half_y, BM::kHalfZ)),
                                        btBoxShape(btVector3(kWalls[2].half_x, kWalls[2].half_y, BM::kHalfZ))};
  std::array<btCollisionObject, 3> walls;
  std::unique_ptr<btMultiBody> body;
  std::unique_ptr<btMultiBodyLinkCollider> frame_collider, block_collider;
  std::unique_ptr<btMultiBodyJointLimitConstraint> limit_x, limit_y;
  btAlignedObjectArray<btQuaternion> scratch_rotations;  // kept so that resets do not allocate
  btAlignedObjectArray<btVector3> scratch_positions;
  double frame_mass = 0, block_mass = 0;

  Bullet() {
    for (btBoxShape* s : {&block_shape, &frame_shape}) s->setMargin(kBoxMargin);
    block_mass = BM::kDensity * 8 * BM::kHalfX * BM::kHalfY * BM::kHalfZ;
    frame_mass = BM::kDensity * 8 * kFrameHalf * kFrameHalf * kFrameHalf;
    btVector3 block_inertia, frame_inertia;
    block_shape.calculateLocalInertia(block_mass, block_inertia);
    frame_shape.calculateLocalInertia(frame_mass, frame_inertia);

    // A world-fixed base; the x slide; the y slide carried by it, holding the block with its centre 5 cm up. The
    // joint positions are then the block's world x and y.
    body = std::make_unique<btMultiBody>(2, 0, btVector3(0, 0, 0), /*fixedBase=*/true, /*canSleep=*/false);
    const btVector3 zero(0, 0, 0);
    const btQuaternion same = btQuaternion::getIdentity();
    body->setupPrismatic(0, frame_mass, frame_inertia, -1, same, btVector3(1, 0, 0), zero, zero, true);
    body->setupPrismatic(1, block_mass, block_inertia, 0, same, btVector3(0, 1, 0), zero, btVector3(0, 0, BM::kHalfZ),
                         true);
    body->finalizeMultiDof();
    world.addMultiBody(body.get());

    // The frame's collider meets nothing; it is kept so that the x slide is part of the body's simulation island.
    frame_collider = std::make_unique<btMultiBodyLinkCollider>(body.get(), 0);
    frame_collider->setCollisionShape(&frame_shape);
    world.addCollisionObject(frame_collider.get(), kBlockGroup, 0);
    body->getLink(0).m_collider = frame_collider.get();
    block_collider = std::make_unique<btMultiBodyLinkCollider>(body.get(), 1);
    block_collider->setCollisionShape(&block_shape);
    block_collider->setFriction(BM::kBlockFriction);
    block_collider->setRestitution(0);
    world.addCollisionObject(block_collider.get(), kBlockGroup, kWallGroup);
    body->getLink(1).m_collider = block_collider.get();

    for (std::size_t i = 0; i < walls.size(); ++i) {
      wall_shapes[i].setMargin(kBoxMargin);
      walls[i].setCollisionShape(&wall_shapes[i]);
      walls[i].setWorldTransform(btTransform(same, btVector3(kWalls[i].x, kWalls[i].y, BM::kHalfZ)));
      walls[i].setFriction(BM::kWallFriction);
      walls[i].setRestitution(0);
      world.addCollisionObject(&walls[i], kWallGroup, kBlockGroup);
    }
    update_colliders();

    limit_x = std::make_unique<btMultiBodyJointLimitConstraint>(body.get(), 0, kSlideX[0], kSlideX[1]);
    limit_y = std::make_unique<btMultiBodyJointLimitConstraint>(body.get(), 1, kSlideY[0], kSlideY[1]);
    world.addMultiBodyConstraint(limit_x.get());
    world.addMultiBodyConstraint(limit_y.get());

    world.setGravity(btVector3(0, 0, 0));
    use_pybullet_solver(world.getSolverInfo());
  }

  ~Bullet() {
    world.removeMultiBodyConstraint(limit_y.get());
    world.removeMultiBodyConstraint(limit_x.get());
    for (btCollisionObject& w : walls) world.removeCollisionObject(&w);
    world.removeCollisionObject(block_collider.get());
    world.removeCollisionObject(frame_collider.get());
    world.removeMultiBody(body.get());
  }

  /// Moves the colliders to the links' poses (after the joint state was set directly).
  void update_colliders() { body->updateCollisionObjectWorldTransforms(scratch_rotations, scratch_positions); }

  void step(double fx, double fy) {
    body->addJointTorque(0, fx);
    body->addJointTorque(1, fy);
    world.stepSimulation(BM::kDt, 1, BM::kDt);
  }
};

Block2D::Block2D(const Block2DDef& def) : Env(block_spec(def)), def_(def), bullet_(std::make_unique<Bullet>()) {}

Block2D::~Block2D() = default;

Block2D::State Block2D::state() const {
  const btMultiBody& b = *bullet_->body;
  return {b.getJointPos(0), b.getJointPos(1), b.getJointVel(0), b.getJointVel(1)};
}

void Block2D::set_state(const State& s) {
  btMultiBody& b = *bullet_->body;
  b.setJointPos(0, s.x);
  b.setJointPos(1, s.y);
  b.setJointVel(0, s.x_dot);
  b.setJointVel(1, s.y_dot);
  b.clearForcesAndTorques();
  b.clearConstraintForces();
  // Cached contact points carry warm-start impulses from before the jump: drop them, keep the caches themselves.
  btCollisionDispatcher& d = bullet_->dispatcher;
  for (int m = 0; m < d.getNumManifolds(); ++m) d.getManifoldByIndexInternal(m)->clearManifold();
  if (std::isfinite(s.x) && std::isfinite(s.y)) bullet_->update_colliders();
}

double Block2D::mass_x() const { return bullet_->body->getLinkMass(0) + bullet_->body->getLinkMass(1); }
double Block2D::mass_y() const { return bullet_->body->getLinkMass(1); }

std::array<double, 4> Block2D::joint_ranges() const {
  const Bullet& b = *bullet_;
  return {b.limit_x->getLowerBound(), b.limit_x->getUpperBound(), b.limit_y->getLowerBound(),
          b.limit_y->getUpperBound()};
}

double Block2D::contact_friction() const {
  const btCollisionDispatcher& d = bullet_->dispatcher;
  for (int m = 0; m < d.getNumManifolds(); ++m) {
    const btPersistentManifold* pm = d.getManifoldByIndexInternal(m);
    for (int k = 0; k < pm->getNumContacts(); ++k)
      if (pm->getContactPoint(k).getDistance() <= 0) return pm->getContactPoint(k).m_combinedFriction;
  }
  return NAN;
}

double Block2D::reward(double dx, double dy, double vx, double vy, double fx, double fy, bool last) {
  constexpr double w = 1, c = 2, alpha = 1e-5;
  const double d2 = dx * dx + dy * dy;
  const double position = w * d2 + c * std::log(d2 + alpha) - c * std::log(alpha);  // >= 0, 0 at the goal
  return 0.01 * (-(last ? 10 : 1) * position - 0.1 * (vx * vx + vy * vy) - 1e-3 * (fx * fx + fy * fy));
}

std::optional<bool> Block2D::success() const {
  const State s = state();
  return std::hypot(s.x - BM::kGoalX, s.y - BM::kGoalY) < BM::kInsertedTolerance;
}

void Block2D::on_reset(Eigen::Ref<Eigen::VectorXd> obs) {
  // One draw moves the start along a segment, as the official reset does.
  const double u = rng().uniform(-1.0, 1.0);
  set_state({BM::kStartX + u * BM::kStartShiftX, BM::kStartY + u * BM::kStartShiftY, 0, 0});
  observe(obs);
}

namespace {

/// False for a non-finite or runaway state.
bool sane(const Block2D::State& s) {
  return std::abs(s.x_dot) < kBlockRunawaySpeed && std::abs(s.y_dot) < kBlockRunawaySpeed && std::isfinite(s.x) &&
         std::isfinite(s.y);
}

}  // namespace

Env::Transition Block2D::on_step(const Eigen::VectorXd& action, Eigen::Ref<Eigen::VectorXd> obs) {
  Transition t;
  if (!sane(state())) {  // a broken state is not handed to Bullet again
    t.physics_error = true;
    observe(obs);
    return t;
  }
  const double fx = BM::kMaxForce * action[0], fy = BM::kMaxForce * action[1];
  bullet_->step(fx, fy);
  const State s = state();
  t.physics_error = !sane(s);
  const bool last = elapsed_steps() + 1 >= spec().max_episode_steps;
  t.reward = reward(s.x - BM::kGoalX, s.y - BM::kGoalY, s.x_dot, s.y_dot, fx, fy, last);
  t.terminated = last;
  observe(obs);
  return t;
}

void Block2D::step_physics_only(const Eigen::Ref<const Eigen::VectorXd>& action) {
  bullet_->step(BM::kMaxForce * action[0], BM::kMaxForce * action[1]);
}

void Block2D::observe(Eigen::Ref<Eigen::VectorXd> obs) const {
  const State s = state();
  obs << s.x - BM::kGoalX, s.y - BM::kGoalY, s.x_dot, s.y_dot;
}

Scene Block2D::scene() const {
  const auto box = [](double cx, double cy, double hx, double hy) {
    return std::vector<Point>{{cx - hx, cy - hy}, {cx + hx, cy - hy}, {cx + hx, cy + hy}, {cx - hx, cy + hy}};
  };
  Scene sc;
  sc.camera = {-0.02, 0.6, -0.4, 0.38};
  sc.background = {0.96, 0.96, 0.94, 1};
  // The start segment, faint.
  sc.shapes.push_back(Line{{{BM::kStartX - BM::kStartShiftX, BM::kStartY - BM::kStartShiftY},
                            {BM::kStartX + BM::kStartShiftX, BM::kStartY + BM::kStartShiftY}},
                           {0.8, 0.8, 0.8, 1},
                           0.004});
  for (const Wall& w : kWalls)
    sc.shapes.push_back(Polygon{box(w.x, w.y, w.half_x, w.half_y), {0.45, 0.45, 0.5, 1}, {0.25, 0.25, 0.3, 1}});
  sc.shapes.push_back(Polygon{box(BM::kGoalX, BM::kGoalY, BM::kHalfX, BM::kHalfY), kNoColour, {0.2, 0.6, 0.3, 1}});
  const State s = state();
  const bool inserted = success().value_or(false);
  const Colour block = inserted ? Colour{0.2, 0.65, 0.3, 1} : Colour{0.2, 0.4, 0.8, 1};
  sc.shapes.push_back(Polygon{box(s.x, s.y, BM::kHalfX, BM::kHalfY), block, {0.1, 0.2, 0.4, 1}});
  return sc;
}

}  // namespace koop::envs
