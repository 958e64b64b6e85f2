#include "koop/envs/locomotor.hpp"

#include <algorithm>
#include <cmath>

#include "koop/envs/bullet_settings.hpp"
#include "koop/envs/locomotor_world.hpp"

namespace koop::envs {

using locomotor::Joint;
using locomotor::LocomotorWorld;

namespace {

constexpr double kTargetX = 1000, kTargetY = 0;  // the walking target, 1 km down +x
constexpr double kObsClip = 5;
constexpr double kRunaway = 1e3;                 // m/s or rad/s; far beyond any gait, a sign of a blow-up

EnvSpec locomotor_spec(const std::string& name, const locomotor::Robot& robot, int max_episode_steps) {
  int joints = 0;
  for (const locomotor::Body& b : robot.bodies) joints += b.power_coef > 0 ? 1 : 0;
  EnvSpec s;
  s.name = name;
  s.act_dim = joints;
  s.obs_dim = 8 + 2 * joints + static_cast<int>(robot.feet.size());
  s.obs_high = constant_bounds(s.obs_dim, INFINITY);
  s.obs_low = -s.obs_high;
  s.act_low = constant_bounds(joints, -1);
  s.act_high = constant_bounds(joints, 1);
  s.max_episode_steps = max_episode_steps;
  s.dt = locomotor::kDt;
  return s;
}


}  // namespace

Locomotor::Locomotor(const std::string& name, const locomotor::Robot& robot, int max_episode_steps,
                     bool terminate_when_dead, View view)
    : Env(locomotor_spec(name, robot, max_episode_steps)),
      world_(std::make_unique<LocomotorWorld>(robot)),
      terminate_when_dead_(terminate_when_dead),
      view_(view) {
  for (int i = 0; i < static_cast<int>(robot.bodies.size()); ++i) {
    const locomotor::Body& b = robot.bodies[static_cast<std::size_t>(i)];
    if (b.power_coef <= 0) continue;
    if (b.joint == Joint::Fixed || !b.limited)
      throw EnvError(name + ": actuated body '" + b.name + "' needs a limited joint");
    joints_.push_back(i);
  }
  feet_ = robot.feet;
  const auto n = static_cast<Eigen::Index>(joints_.size());
  torques_.setZero(n);
  max_torque_.resize(n);
  for (Eigen::Index k = 0; k < n; ++k) {
    const int body = joints_[static_cast<std::size_t>(k)];
    max_torque_[k] = robot.power * robot.bodies[static_cast<std::size_t>(body)].power_coef;
  }
  joint_rel_pos_.setZero(n);
  joint_speed_.setZero(n);
  feet_contact_.setZero(static_cast<Eigen::Index>(feet_.size()));
}

Locomotor::~Locomotor() = default;

void Locomotor::apply(const Eigen::VectorXd& action) {
  torques_ = max_torque_.cwiseProduct(action);
  world_->step(torques_.data());
}

void Locomotor::on_reset(Eigen::Ref<Eigen::VectorXd> obs) {
  world_->restart();
  btMultiBody& b = world_->body();
  for (const int j : joints_) {
    b.setJointPos(j, rng().uniform(-0.1, 0.1));
    b.setJointVel(j, 0);
  }
  world_->update_kinematics();
  feet_contact_.setZero();
  initial_z_ = world_->link_transform(world_->robot().torso).getOrigin().z();
  observe(obs);
  potential_ = -target_dist_ / locomotor::kDt;
  terms_ = {};
}

Env::Transition Locomotor::on_step(const Eigen::VectorXd& action, Eigen::Ref<Eigen::VectorXd> obs) {
  Transition t;
  // A state that is already broken is not handed to Bullet again.
  if (!sane()) {
    t.physics_error = true;
    observe(obs);
    return t;
  }
  apply(action);
  observe(obs);  // with the contacts of the previous step, as pybullet's calc_state sees them
  terms_.alive = alive_bonus(obs[0] + initial_z_, pitch_, feet_contact_);
  t.terminated = terminate_when_dead_ && terms_.alive < 0;
  const double old_potential = potential_;
  potential_ = -target_dist_ / locomotor::kDt;
  terms_.progress = potential_ - old_potential;
  for (std::size_t f = 0; f < feet_.size(); ++f)
    feet_contact_[static_cast<Eigen::Index>(f)] = world_->touches_floor(feet_[f]) ? 1.0 : 0.0;
  const Eigen::VectorXd& a = unclipped_action();
  terms_.electricity = -2.0 * a.cwiseProduct(joint_speed_).cwiseAbs().mean() - 0.1 * a.squaredNorm() / a.size();
  terms_.joints_at_limit = -0.1 * static_cast<double>((joint_rel_pos_.array().abs() > 0.99).count());
  t.reward = terms_.alive + terms_.progress + terms_.electricity + terms_.joints_at_limit;
  t.physics_error = !sane();
  return t;
}

void Locomotor::step_physics_only(const Eigen::Ref<const Eigen::VectorXd>& action) {
  torques_ = max_torque_.cwiseProduct(action);
  world_->step(torques_.data());
}

void Locomotor::observe(Eigen::Ref<Eigen::VectorXd> obs) {
  const int torso = world_->robot().torso;
  const btTransform pose = world_->link_transform(torso);
  btScalar yaw = 0, pitch = 0, roll = 0;
  pose.getRotation().getEulerZYX(yaw, pitch, roll);
  const btVector3 centre = world_->parts_centre();
  const double dx = kTargetX - centre.x(), dy = kTargetY - centre.y();
  target_dist_ = std::hypot(dy, dx);
  const double to_target = std::atan2(dy, dx) - yaw;
  // The torso's velocity turned by −yaw about z: forward/sideways in the robot's heading.
  const btVector3 v = world_->link_velocity(torso);
  const double c = std::cos(-yaw), s = std::sin(-yaw);
  pitch_ = pitch;
  obs[0] = pose.getOrigin().z() - initial_z_;
  obs[1] = std::sin(to_target);
  obs[2] = std::cos(to_target);
  obs[3] = 0.3 * (c * v.x() - s * v.y());
  obs[4] = 0.3 * (s * v.x() + c * v.y());
  obs[5] = 0.3 * v.z();
  obs[6] = roll;
  obs[7] = pitch;
  const btMultiBody& b = world_->body();
  const auto& bodies = world_->robot().bodies;
  for (std::size_t k = 0; k < joints_.size(); ++k) {
    const locomotor::Body& body = bodies[static_cast<std::size_t>(joints_[k])];
    const double mid = 0.5 * (body.lower + body.upper);
    const auto e = static_cast<Eigen::Index>(k);
    joint_rel_pos_[e] = 2 * (b.getJointPos(joints_[k]) - mid) / (body.upper - body.lower);
    joint_speed_[e] = 0.1 * b.getJointVel(joints_[k]);
    obs[8 + 2 * e] = joint_rel_pos_[e];
    obs[9 + 2 * e] = joint_speed_[e];
  }
  obs.tail(feet_contact_.size()) = feet_contact_;
  obs = obs.cwiseMax(-kObsClip).cwiseMin(kObsClip);
}

bool Locomotor::sane() const {
  const btMultiBody& b = world_->body();
  auto ok = [](double x, double limit) { return std::isfinite(x) && std::abs(x) < limit; };
  for (int i = 0; i < b.getNumLinks(); ++i) {
    if (world_->robot().bodies[static_cast<std::size_t>(i)].joint == Joint::Fixed) continue;
    if (!ok(b.getJointPos(i), INFINITY) || !ok(b.getJointVel(i), kRunaway)) return false;
  }
  for (int k = 0; k < 3; ++k)
    if (!ok(b.getBasePos()[k], INFINITY) || !ok(b.getBaseVel()[k], kRunaway) || !ok(b.getBaseOmega()[k], kRunaway))
      return false;
  const btQuaternion& r = b.getWorldToBaseRot();
  return std::isfinite(r.x()) && std::isfinite(r.y()) && std::isfinite(r.z()) && std::isfinite(r.w());
}

Locomotor::State Locomotor::state() const {
  const int torso = world_->robot().torso;
  State s;
  const auto n = static_cast<Eigen::Index>(joints_.size());
  s.joint_pos.resize(n);
  s.joint_vel.resize(n);
  for (Eigen::Index k = 0; k < n; ++k) {
    s.joint_pos[k] = world_->body().getJointPos(joints_[static_cast<std::size_t>(k)]);
    s.joint_vel[k] = world_->body().getJointVel(joints_[static_cast<std::size_t>(k)]);
  }
  const btTransform pose = world_->link_transform(torso);
  const btQuaternion q = pose.getRotation();
  s.torso_position = eigen(pose.getOrigin());
  s.torso_orientation = Eigen::Quaterniond(q.w(), q.x(), q.y(), q.z());
  s.torso_velocity = eigen(world_->link_velocity(torso));
  s.torso_angular_velocity = eigen(world_->link_angular_velocity(torso));
  return s;
}

void Locomotor::set_state(const State& s) {
  const auto n = static_cast<Eigen::Index>(joints_.size());
  if (s.joint_pos.size() != n || s.joint_vel.size() != n)
    throw EnvError(spec().name + ": set_state needs " + std::to_string(n) + " joint positions and velocities");
  btMultiBody& b = world_->body();
  for (Eigen::Index k = 0; k < n; ++k) {
    b.setJointPos(joints_[static_cast<std::size_t>(k)], s.joint_pos[k]);
    b.setJointVel(joints_[static_cast<std::size_t>(k)], s.joint_vel[k]);
  }
  const locomotor::Robot& robot = world_->robot();
  const Eigen::Quaterniond& o = s.torso_orientation;
  if (robot.floating_base) {
    b.setBasePos(bt(s.torso_position));
    b.setWorldToBaseRot(btQuaternion(o.x(), o.y(), o.z(), o.w()).inverse());
    b.setBaseVel(bt(s.torso_velocity));
    b.setBaseOmega(bt(s.torso_angular_velocity));
  } else {
    // A planar root: slides and a hinge with orthogonal axes above the torso. The hinge turns the torso about its
    // pivot, so the slides place the pivot: the centre of mass less its turned offset.
    Eigen::Vector3d origin = Eigen::Vector3d::Zero();
    for (int i = robot.torso; i >= 0; i = robot.bodies[static_cast<std::size_t>(i)].parent)
      origin += robot.bodies[static_cast<std::size_t>(i)].origin;
    const btVector3 c = world_->com(robot.torso);
    const Eigen::Vector3d offset = o * Eigen::Vector3d(c.x(), c.y(), c.z());
    const Eigen::Vector3d pivot = s.torso_position - offset;
    const Eigen::Vector3d pivot_velocity = s.torso_velocity - s.torso_angular_velocity.cross(offset);
    for (int i = robot.torso; i >= 0; i = robot.bodies[static_cast<std::size_t>(i)].parent) {
      const locomotor::Body& body = robot.bodies[static_cast<std::size_t>(i)];
      const Eigen::Vector3d axis = body.axis.normalized();
      if (body.joint == Joint::Prismatic) {
        b.setJointPos(i, axis.dot(pivot - origin));
        b.setJointVel(i, axis.dot(pivot_velocity));
      } else if (body.joint == Joint::Revolute) {
        b.setJointPos(i, 2 * std::atan2(axis.dot(o.vec()), o.w()));
        b.setJointVel(i, axis.dot(s.torso_angular_velocity));
      }
    }
  }
  b.clearForcesAndTorques();
  // A non-finite state is kept for the blow-up guard to find, but never handed to the collision world.
  const bool finite = s.joint_pos.allFinite() && s.torso_position.allFinite() && o.coeffs().allFinite();
  if (finite) world_->update_kinematics();
}

std::vector<std::string> Locomotor::body_names() const {
  std::vector<std::string> names;
  if (world_->robot().floating_base) names.push_back(world_->robot().base.name);
  for (const locomotor::Body& b : world_->robot().bodies) names.push_back(b.name);
  return names;
}

std::vector<std::string> Locomotor::foot_names() const {
  std::vector<std::string> names;
  const locomotor::Robot& robot = world_->robot();
  for (const int f : feet_) names.push_back(f < 0 ? robot.base.name : robot.bodies[static_cast<std::size_t>(f)].name);
  return names;
}

int Locomotor::body_index(const std::string& name) const {
  const locomotor::Robot& robot = world_->robot();
  if (robot.floating_base && robot.base.name == name) return -1;
  for (std::size_t i = 0; i < robot.bodies.size(); ++i)
    if (robot.bodies[i].name == name) return static_cast<int>(i);
  std::string known;
  for (const std::string& n : body_names()) known += (known.empty() ? "" : ", ") + n;
  throw EnvError(spec().name + ": no body '" + name + "' (known: " + known + ")");
}

double Locomotor::body_mass(const std::string& name) const { return world_->mass(body_index(name)); }

Eigen::Vector3d Locomotor::body_inertia(const std::string& name) const {
  return eigen(world_->inertia(body_index(name)));
}

double Locomotor::total_mass() const {
  double sum = world_->mass(-1);
  for (std::size_t i = 0; i < world_->robot().bodies.size(); ++i) sum += world_->mass(static_cast<int>(i));
  return sum;
}

bool Locomotor::touches_floor(const std::string& name) const { return world_->touches_floor(body_index(name)); }

Eigen::VectorXd Locomotor::joint_lower() const {
  Eigen::VectorXd v(static_cast<Eigen::Index>(joints_.size()));
  for (std::size_t k = 0; k < joints_.size(); ++k)
    v[static_cast<Eigen::Index>(k)] = world_->robot().bodies[static_cast<std::size_t>(joints_[k])].lower;
  return v;
}

Eigen::VectorXd Locomotor::joint_upper() const {
  Eigen::VectorXd v(static_cast<Eigen::Index>(joints_.size()));
  for (std::size_t k = 0; k < joints_.size(); ++k)
    v[static_cast<Eigen::Index>(k)] = world_->robot().bodies[static_cast<std::size_t>(joints_[k])].upper;
  return v;
}

Eigen::VectorXd Locomotor::max_torques() const { return max_torque_; }

Eigen::Vector3d Locomotor::torso_rpy() const {
  btScalar yaw = 0, pitch = 0, roll = 0;
  world_->link_transform(world_->robot().torso).getRotation().getEulerZYX(yaw, pitch, roll);
  return {roll, pitch, yaw};
}

Eigen::Vector2d Locomotor::parts_centre() const {
  const btVector3 c = world_->parts_centre();
  return {c.x(), c.y()};
}

}  // namespace koop::envs
