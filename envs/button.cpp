#include "koop/envs/button.hpp"

// First: its Bullet includes silence a warning of Bullet's own that later includes would trip first.
#include "koop/envs/deformable_world.hpp"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "koop/envs/bullet_settings.hpp"
#include "koop/envs/button_cloth.hpp"

namespace koop::envs {

namespace {

using M = ButtonModel;

constexpr double kClothGravity = 9.8;       // gravity on the cloth (its own force) and on the anchors
constexpr double kRigidFriction = 0.5;      // the URDF default: the torso, the buttons and the anchors
constexpr double kFloorFriction = 1.0;      // pybullet_data's plane
constexpr double kClothFriction = 0.1;      // kDF; Bullet multiplies it by the rigid body's friction
constexpr double kClothMargin = 0.02;       // pybullet's deformable default (DEDO leaves it unset)
constexpr double kHullMargin = 0.001;
// A cloth node this far out or this fast has blown up: the anchors end the episode at 20 m and 20 m/s, and what
// they drag stays near them.
constexpr double kBlowUpDistance = 5 * ButtonModel::kWorkspace, kBlowUpSpeed = 1e3;
constexpr double kLostClothReward = -800;  // DEDO's reward for a hole loop lost to NaN: a blow-up is never a prize
constexpr int kCylinderSides = 32;          // pybullet builds URDF cylinders as 32-sided hulls
const btVector3 kGoals[2] = {btVector3(1.95, 0, 2.70), btVector3(2.25, 0, 1.40)};
const btVector3 kButtonBases[2] = {btVector3(1.95, 0.20, 2.70), btVector3(2.25, 0.20, 1.40)};

EnvSpec button_spec(const ButtonDef& d) {
  EnvSpec s;
  s.name = "Button";
  s.obs_dim = 12;
  s.act_dim = 6;
  s.obs_high = Eigen::VectorXd(12);
  for (int a = 0; a < 2; ++a) {
    s.obs_high.segment(6 * a, 3).setConstant(M::kWorkspace);
    s.obs_high.segment(6 * a + 3, 3).setConstant(1.0);
  }
  s.obs_low = -s.obs_high;
  s.act_low = constant_bounds(6, -1);
  s.act_high = constant_bounds(6, 1);
  s.max_episode_steps = d.max_episode_steps;
  s.dt = M::kDt * M::kSubsteps;
  return s;
}

/// A cylinder along world y as pybullet's URDF importer builds it: the hull of two 32-gons.
std::unique_ptr<btConvexHullShape> cylinder_hull(double radius, double length) {
  auto hull = std::make_unique<btConvexHullShape>();
  for (double y : {-0.5 * length, 0.5 * length})
    for (int k = 0; k < kCylinderSides; ++k) {
      const double a = 2 * std::numbers::pi * k / kCylinderSides;
      hull->addPoint(btVector3(radius * std::cos(a), y, radius * std::sin(a)), false);
    }
  hull->setMargin(kHullMargin);
  hull->recalcLocalAabb();
  return hull;
}

}  // namespace

/// One episode's Bullet world, in construction order (each member needs the ones before it).
struct Button::Bullet {
  btSoftBodyRigidBodyCollisionConfiguration config;
  btCollisionDispatcher dispatcher{&config};
  btDbvtBroadphase broadphase;
  btDeformableBodySolver deformable_solver;
  btDeformableMultiBodyConstraintSolver solver;
  DeformableWorld world{&dispatcher, &broadphase, &solver, &config, &deformable_solver};
  ButtonCloth mesh = button_cloth();
  std::vector<std::unique_ptr<btCollisionShape>> shapes;
  std::vector<std::unique_ptr<btRigidBody>> statics;  // floor, torso, button stems and heads, the pin holder
  btRigidBody* pin_holder = nullptr;
  std::unique_ptr<btSoftBody> cloth;
  std::unique_ptr<btDeformableMassSpringForce> springs;
  std::unique_ptr<btDeformableGravityForce> cloth_gravity;
  std::unique_ptr<btCompoundShape> anchor_shape;
  std::unique_ptr<btSphereShape> anchor_sphere;
  std::array<std::unique_ptr<btRigidBody>, 2> anchors;

  Bullet() {
    solver.setDeformableSolver(&deformable_solver);
    world.setGravity(btVector3(0, 0, -kClothGravity));
    btSoftBodyWorldInfo& info = world.getWorldInfo();
    info.m_gravity = btVector3(0, 0, -kClothGravity);
    info.m_sparsesdf.Initialize();
    info.m_sparsesdf.setDefaultVoxelsz(0.25);  // DEDO's voxel size
    info.m_sparsesdf.Reset();
    world.setForceUpdateAllAabbs(false);
    // pybullet's physics-server defaults (not pybullet_envs' 5 iterations at ERP 0.9).
    use_pybullet_solver(world.getSolverInfo(), /*iterations=*/50, /*contact_erp=*/0.08);

    // In DEDO's order: the floor, the cloth with its pinned edge, then the torso and the buttons.
    add_static(std::make_unique<btBoxShape>(btVector3(100, 100, 5)), btVector3(0, 0, -5), kFloorFriction);
    build_cloth();
    // The pinned edge: each node attached to a static body that collides with nothing, as pybullet anchors a
    // node to a fixed base without a collision shape (the node keeps its mass).
    pin_holder = add_static(std::make_unique<btSphereShape>(0.01), btVector3(0, 0, 0), 0, /*collides=*/false);
    for (int n : mesh.pinned) cloth->appendDeformableAnchor(n, pin_holder);
    add_static(std::make_unique<btBoxShape>(btVector3(1.5, 1.5, 2)), btVector3(1.5, -1.5, 2), kRigidFriction);
    for (const btVector3& b : kButtonBases) {
      // Stem (radius 0.035, 0.35 long) and head (radius 0.105, 0.035 thick) along +y, 7 cm above the base.
      add_static(cylinder_hull(0.035, 0.35), b + btVector3(0, 0, 0.07), kRigidFriction);
      add_static(cylinder_hull(0.105, 0.035), btVector3(b.x(), 0.375, b.z() + 0.07), kRigidFriction);
    }
  }

  ~Bullet() {
    for (auto& a : anchors)
      if (a) world.removeRigidBody(a.get());
    if (cloth) world.removeSoftBody(cloth.get());
    for (auto& s : statics) world.removeRigidBody(s.get());
  }

  btRigidBody* add_static(std::unique_ptr<btCollisionShape> shape, const btVector3& at, double friction,
                          bool collides = true) {
    btRigidBody::btRigidBodyConstructionInfo ci(0, nullptr, shape.get());
    ci.m_startWorldTransform.setOrigin(at);
    ci.m_friction = friction;
    ci.m_restitution = 0;
    statics.push_back(std::make_unique<btRigidBody>(ci));
    shapes.push_back(std::move(shape));
    btRigidBody* body = statics.back().get();
    if (collides)
      world.addRigidBody(body);
    else
      world.addRigidBody(body, 0, 0);
    return body;
  }

  void build_cloth() {
    std::vector<btScalar> xyz;
    for (const Eigen::Vector3d& p : mesh.nodes) xyz.insert(xyz.end(), {p.x(), p.y(), p.z()});
    std::vector<int> tri;
    for (const auto& t : mesh.triangles) tri.insert(tri.end(), t.begin(), t.end());
    // The links in the mesh's order: Bullet's shuffle of them draws its process-wide generator (deformable_world.hpp),
    // and their order only changes the rounding of the spring sums.
    cloth.reset(btSoftBodyHelpers::CreateFromTriMesh(world.getWorldInfo(), xyz.data(), tri.data(),
                                                     static_cast<int>(mesh.triangles.size()),
                                                     /*randomizeConstraints=*/false));
    btSoftBody& c = *cloth;
    c.m_cfg.kKHR = 1;
    c.m_cfg.kCHR = 1;
    c.m_cfg.kDF = kClothFriction;
    c.m_cfg.collisions = btSoftBody::fCollision::SDF_RD | btSoftBody::fCollision::SDF_MDF |
                         btSoftBody::fCollision::SDF_RDF | btSoftBody::fCollision::VF_DD;
    c.setCollisionFlags(0);
    btSoftBody::Material* bending = c.appendMaterial();
    bending->m_flags -= btSoftBody::fMaterial::DebugDraw;
    c.generateBendingConstraints(2, bending);
    c.setTotalMass(M::kClothMass);
    c.setSelfCollision(true);
    c.setSpringStiffness(0.5);  // self-collision repulsion
    c.setGravityFactor(1);
    c.setCacheBarycenter(false);
    c.initializeFaceTree();
    c.getCollisionShape()->setMargin(kClothMargin);
    world.addSoftBody(cloth.get());
    // Mass-spring links of stiffness 10 (bending links 10 as well), damping 0.1 along every direction.
    springs = std::make_unique<btDeformableMassSpringForce>(10, 0.1, /*conserve_angular=*/false, /*bending_k=*/10);
    world.addForce(cloth.get(), springs.get());
    cloth_gravity = std::make_unique<btDeformableGravityForce>(btVector3(0, 0, -kClothGravity));
    world.addForce(cloth.get(), cloth_gravity.get());
  }

  /// The two anchors at their corners' current positions, each holding its node.
  void attach_anchors() {
    anchor_sphere = std::make_unique<btSphereShape>(M::kAnchorRadius);
    anchor_shape = std::make_unique<btCompoundShape>();
    anchor_shape->addChildShape(btTransform::getIdentity(), anchor_sphere.get());
    btVector3 inertia(0, 0, 0);
    anchor_shape->calculateLocalInertia(M::kAnchorMass, inertia);  // the compound's box-of-bounds estimate
    for (int a = 0; a < 2; ++a) {
      btRigidBody::btRigidBodyConstructionInfo ci(M::kAnchorMass, nullptr, anchor_shape.get(), inertia);
      ci.m_startWorldTransform.setOrigin(cloth->m_nodes[mesh.anchors[static_cast<std::size_t>(a)]].m_x);
      ci.m_friction = kRigidFriction;
      ci.m_restitution = 0;
      ci.m_linearDamping = 0;
      ci.m_angularDamping = 0;
      auto body = std::make_unique<btRigidBody>(ci);
      body->setActivationState(DISABLE_DEACTIVATION);
      world.addRigidBody(body.get());
      cloth->appendDeformableAnchor(mesh.anchors[static_cast<std::size_t>(a)], body.get());
      anchors[static_cast<std::size_t>(a)] = std::move(body);
    }
  }

  /// One Bullet step with each anchor pushed towards its target velocity (none: no force).
  void substep(const double* targets) {
    if (targets != nullptr)
      for (int a = 0; a < 2; ++a) {
        btRigidBody& body = *anchors[static_cast<std::size_t>(a)];
        const btVector3 v = body.getLinearVelocity();
        btVector3 force;
        for (int k = 0; k < 3; ++k)
          force[k] = std::clamp(M::kControlGain * (targets[3 * a + k] - v[k]), -M::kMaxAnchorForce, M::kMaxAnchorForce);
        // pybullet applies it in the body's own frame (LINK_FRAME), so it turns with the anchor.
        body.applyCentralForce(body.getWorldTransform().getBasis() * force);
      }
    world.stepSimulation(M::kDt, 0);
  }
};

Button::Button(const ButtonDef& def) : Env(button_spec(def)), def_(def) {}

Button::~Button() = default;

int Button::node_count() const { return bullet_ ? bullet_->cloth->m_nodes.size() : 0; }

double Button::cloth_mass() const { return bullet_ ? bullet_->cloth->getTotalMass() : 0; }

int Button::self_contacts() const { return bullet_ ? bullet_->cloth->m_faceNodeContacts.size() : 0; }

Eigen::Vector3d Button::node_position(int i) const { return eigen(bullet_->cloth->m_nodes[i].m_x); }

void Button::set_node_velocity(int i, const Eigen::Vector3d& v) {
  bullet_->cloth->m_nodes[i].m_v = btVector3(v.x(), v.y(), v.z());
}

void Button::set_anchor_velocity(int a, const Eigen::Vector3d& v) {
  bullet_->anchors[static_cast<std::size_t>(a)]->setLinearVelocity(btVector3(v.x(), v.y(), v.z()));
}

Eigen::Vector3d Button::hole_centre(int h) const {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (int n : bullet_->mesh.loops[static_cast<std::size_t>(h)]) sum += node_position(n);
  return sum / 12.0;
}

Eigen::Vector3d Button::goal(int h) { return eigen(kGoals[h]); }

Eigen::Vector3d Button::anchor_position(int a) const {
  return eigen(bullet_->anchors[static_cast<std::size_t>(a)]->getWorldTransform().getOrigin());
}

Eigen::Vector3d Button::anchor_velocity(int a) const {
  return eigen(bullet_->anchors[static_cast<std::size_t>(a)]->getLinearVelocity());
}

double Button::state_reward() const {
  const double mean = 0.5 * ((hole_centre(0) - goal(0)).norm() + (hole_centre(1) - goal(1)).norm());
  return -mean / M::kWorkspace;
}

std::optional<bool> Button::success() const {
  if (!bullet_) return false;
  return -state_reward() * M::kWorkspace < M::kSuccessDistance;
}

bool Button::cloth_sane() const {
  const btSoftBody& c = *bullet_->cloth;
  for (int i = 0; i < c.m_nodes.size(); ++i) {
    const btVector3& x = c.m_nodes[i].m_x;
    // Written so that a NaN fails the comparisons.
    if (!(x.length2() < kBlowUpDistance * kBlowUpDistance && c.m_nodes[i].m_v.length2() < kBlowUpSpeed * kBlowUpSpeed))
      return false;
  }
  return true;
}

void Button::on_reset(Eigen::Ref<Eigen::VectorXd> obs) {
  // DEDO's reset: a fresh world, the cloth pinned, the torso and buttons, one step, then the anchors. Button-v1 has
  // no randomisation: every episode starts the same.
  bullet_.reset();
  bullet_ = std::make_unique<Bullet>();
  bullet_->substep(nullptr);
  bullet_->attach_anchors();
  observe(obs);
}

bool Button::observe(Eigen::Ref<Eigen::VectorXd> obs) const {
  for (int a = 0; a < 2; ++a) {
    obs.segment(6 * a, 3) = anchor_position(a);
    obs.segment(6 * a + 3, 3) = anchor_velocity(a) / M::kVelocityScale;
  }
  const Eigen::VectorXd& hi = spec().obs_high;
  bool inside = true;
  for (Eigen::Index k = 0; k < obs.size(); ++k) {
    if (!(std::abs(obs[k]) <= hi[k])) inside = false;
    obs[k] = std::clamp(obs[k], -hi[k], hi[k]);
  }
  return inside;
}

double Button::release() {
  for (int k = 0; k < M::kReleaseSubsteps && cloth_sane(); ++k) bullet_->substep(nullptr);
  return cloth_sane() ? 400 * state_reward() : kLostClothReward;
}

Env::Transition Button::on_step(const Eigen::VectorXd& action, Eigen::Ref<Eigen::VectorXd> obs) {
  Transition t;
  // A blown-up cloth ends the episode flagged and at DEDO's worst reward (0, the base class's stand-in for a
  // non-finite reward, would be the best there is); it is never handed to Bullet again.
  const auto blown_up = [&] {
    t.physics_error = true;
    t.reward = kLostClothReward;
    observe(obs);
    return t;
  };
  if (!cloth_sane()) return blown_up();
  Button::step_physics_only(action);
  if (!cloth_sane()) return blown_up();
  t.reward = state_reward();
  const bool inside = observe(obs);
  if (!inside) {
    // DEDO's early end (an anchor left the box): the step's reward counted for every step left, then the
    // unpowered anchors and the cloth settle for a second and 400 times the reward there is added.
    t.reward *= spec().max_episode_steps - elapsed_steps();
    t.reward += release();
    t.terminated = true;
  } else if (def_.release_at_end && elapsed_steps() + 1 >= spec().max_episode_steps) {
    t.reward += release();
    t.terminated = true;
  }
  t.physics_error = t.terminated && !cloth_sane();
  return t;
}

void Button::step_physics_only(const Eigen::Ref<const Eigen::VectorXd>& action) {
  double targets[6];
  for (int k = 0; k < 6; ++k) targets[k] = M::kMaxAnchorSpeed * action[k];
  for (int s = 0; s < M::kSubsteps; ++s) bullet_->substep(targets);
}

Scene Button::scene() const {
  Scene sc;
  sc.background = {0.93, 0.94, 0.96, 1};
  if (!bullet_) return sc;
  // An orthographic view from the front right and a little above: the torso's front face (y = 0) with its buttons,
  // and the flap hinged at its left edge (the plane x = 0, swinging towards the face) are both in sight. Faces are
  // drawn far to near, shaded by a light over the camera's shoulder.
  const Eigen::Vector3d view = Eigen::Vector3d(-0.6, -1.0, -0.35).normalized();
  const Eigen::Vector3d right = view.cross(Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d up = right.cross(view);
  const Eigen::Vector3d light = Eigen::Vector3d(0.8, 1.0, 0.9).normalized();
  const auto project = [&](const Eigen::Vector3d& p) { return Point{p.dot(right), p.dot(up)}; };
  struct Face {
    double depth;
    Polygon polygon;
  };
  std::vector<Face> faces;
  const auto shade = [&](const Colour& c, const Eigen::Vector3d& normal) {
    const double k = 0.35 + 0.65 * std::abs(normal.normalized().dot(light));
    return Colour{c.r * k, c.g * k, c.b * k, 1};
  };
  const auto add_face = [&](const std::vector<Eigen::Vector3d>& corners, const Colour& colour) {
    Eigen::Vector3d centre = Eigen::Vector3d::Zero();
    Polygon poly;
    for (const auto& p : corners) {
      centre += p;
      poly.points.push_back(project(p));
    }
    centre /= static_cast<double>(corners.size());
    const Eigen::Vector3d normal = (corners[1] - corners[0]).cross(corners[2] - corners[0]);
    poly.fill = shade(colour, normal);
    faces.push_back({centre.dot(view), std::move(poly)});
  };
  // The torso's three faces in sight: front (y = 0), right (x = 3) and top (z = 4).
  const Colour torso{0.72, 0.66, 0.58, 1};
  add_face({{0, 0, 0}, {3, 0, 0}, {3, 0, 4}, {0, 0, 4}}, torso);
  add_face({{3, 0, 0}, {3, -3, 0}, {3, -3, 4}, {3, 0, 4}}, torso);
  add_face({{0, -3, 4}, {0, 0, 4}, {3, 0, 4}, {3, -3, 4}}, torso);
  // The buttons' heads as 16-gons facing +y, and the goals as small squares on the face.
  for (int h = 0; h < 2; ++h) {
    const btVector3& b = kButtonBases[h];
    std::vector<Eigen::Vector3d> rim;
    for (int k = 0; k < 16; ++k) {
      const double a = 2 * std::numbers::pi * k / 16;
      rim.emplace_back(b.x() + 0.105 * std::cos(a), 0.3925, b.z() + 0.07 + 0.105 * std::sin(a));
    }
    add_face(rim, {0.25, 0.25, 0.3, 1});
    const Eigen::Vector3d g = goal(h);
    add_face({g + Eigen::Vector3d(-0.04, 0.001, -0.04), g + Eigen::Vector3d(0.04, 0.001, -0.04),
              g + Eigen::Vector3d(0.04, 0.001, 0.04), g + Eigen::Vector3d(-0.04, 0.001, 0.04)},
             {0.2, 0.6, 0.3, 1});
  }
  const btSoftBody& cloth = *bullet_->cloth;
  const Colour fabric{0.25, 0.45, 0.8, 1};
  for (const auto& t : bullet_->mesh.triangles)
    add_face({eigen(cloth.m_nodes[t[0]].m_x), eigen(cloth.m_nodes[t[1]].m_x), eigen(cloth.m_nodes[t[2]].m_x)},
             fabric);
  std::stable_sort(faces.begin(), faces.end(), [](const Face& a, const Face& b) { return a.depth > b.depth; });
  // The floor's edge in the picture's depth order is behind everything: a line at z = 0.
  sc.shapes.push_back(Line{{project({-1, -3, 0}), project({-1, 4, 0}), project({4, 4, 0})}, {0.6, 0.6, 0.6, 1}, 0.02});
  for (Face& f : faces) sc.shapes.push_back(std::move(f.polygon));
  for (int a = 0; a < 2; ++a)
    sc.shapes.push_back(Circle{project(anchor_position(a)), M::kAnchorRadius, {0.85, 0.3, 0.2, 1}});
  // The camera frames the box the task happens in: the torso and the flap's reach.
  sc.camera = {INFINITY, -INFINITY, INFINITY, -INFINITY};
  for (double x : {-0.3, 3.2})
    for (double y : {-0.5, 3.2})
      for (double z : {0.0, 4.2}) {
        const Point p = project({x, y, z});
        sc.camera = {std::min(sc.camera.x_min, p.x), std::max(sc.camera.x_max, p.x), std::min(sc.camera.y_min, p.y),
                     std::max(sc.camera.y_max, p.y)};
      }
  return sc;
}

}  // namespace koop::envs
