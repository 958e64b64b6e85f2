#include "koop/envs/bipedal_walker.hpp"

#include <cmath>
#include <numbers>

#include "koop/envs/walker_constants.hpp"
#include "koop/envs/walker_world.hpp"

namespace koop::envs {

using namespace walker;

namespace {

EnvSpec walker_spec(const BipedalWalkerDef& d) {
  EnvSpec s;
  s.name = d.hardcore ? "BipedalWalkerHardcore" : "BipedalWalker";
  s.obs_dim = 24;
  s.act_dim = 4;
  const double pi = std::numbers::pi;
  // Declared bounds: ±π for angles, ±5 for speeds, [0, 5] for contacts, [−1, 1] for the lidar.
  const double per_leg_low[5] = {-pi, -5, -pi, -5, 0}, per_leg_high[5] = {pi, 5, pi, 5, 5};
  s.obs_low.resize(24);
  s.obs_high.resize(24);
  s.obs_low.head(4) << -pi, -5, -5, -5;
  s.obs_high.head(4) << pi, 5, 5, 5;
  for (int leg = 0; leg < 2; ++leg)
    for (int k = 0; k < 5; ++k) {
      s.obs_low[4 + 5 * leg + k] = per_leg_low[k];
      s.obs_high[4 + 5 * leg + k] = per_leg_high[k];
    }
  s.obs_low.tail(kLidarRays).setConstant(-1);
  s.obs_high.tail(kLidarRays).setConstant(1);
  s.act_low = constant_bounds(4, -1);
  s.act_high = constant_bounds(4, 1);
  s.max_episode_steps = d.max_episode_steps > 0 ? d.max_episode_steps : (d.hardcore ? 2000 : 1600);
  s.dt = 1 / kFps;
  return s;
}

}  // namespace

BipedalWalker::BipedalWalker(const BipedalWalkerDef& def)
    : Env(walker_spec(def)), def_(def), world_(std::make_unique<WalkerWorld>()) {
  // A world exists from the start so that scene() and the accessors work before the first reset.
  EnvRng construction_rng(0);
  world_->build(def_.hardcore, construction_rng);
}

BipedalWalker::~BipedalWalker() = default;

BipedalWalker::Hull BipedalWalker::hull() const {
  const b2Body& h = world_->hull();
  return {h.GetPosition().x, h.GetPosition().y, h.GetAngle(), h.GetLinearVelocity().x, h.GetLinearVelocity().y,
          h.GetAngularVelocity()};
}

bool BipedalWalker::hull_touched() const { return world_->hull_touched(); }

const Terrain& BipedalWalker::terrain() const { return world_->terrain(); }

void BipedalWalker::set_hull_velocity(double vx, double vy) {
  world_->hull().SetLinearVelocity(b2Vec2(static_cast<float>(vx), static_cast<float>(vy)));
}

void BipedalWalker::move_walker(double dx, double dy) { world_->move_walker(dx, dy); }

double BipedalWalker::shaping() const {
  const b2Body& h = world_->hull();
  return 130.0 * h.GetPosition().x / kScale - 5.0 * std::abs(static_cast<double>(h.GetAngle()));
}

void BipedalWalker::on_reset(Eigen::Ref<Eigen::VectorXd> obs) {
  world_->build(def_.hardcore, rng());
  // The first observation is that of one step with the motors off; its shaping is the baseline for the first reward.
  const double zero[4] = {0, 0, 0, 0};
  world_->apply_action(zero);
  world_->step();
  world_->cast_lidar();
  prev_shaping_ = shaping();
  observe(obs);
}

Env::Transition BipedalWalker::on_step(const Eigen::VectorXd& action, Eigen::Ref<Eigen::VectorXd> obs) {
  Transition t;
  // Never hand Box2D a non-finite state: its assertions would abort the process.
  if (!world_->finite()) {
    t.physics_error = true;
    t.terminated = true;
    observe(obs);
    return t;
  }
  world_->apply_action(action.data());
  world_->step();
  if (!world_->finite()) {
    t.physics_error = true;
    t.terminated = true;
    observe(obs);
    return t;
  }
  world_->cast_lidar();
  observe(obs);

  const double now = shaping();
  t.reward = now - prev_shaping_;
  prev_shaping_ = now;
  t.reward -= kTorqueCost * action.cwiseAbs().sum();

  const double x = world_->hull().GetPosition().x;
  if (world_->hull_touched() || x < 0) {
    t.reward = kFallReward;
    t.terminated = true;
  }
  if (x > kFinishX) t.terminated = true;
  return t;
}

void BipedalWalker::step_physics_only(const Eigen::Ref<const Eigen::VectorXd>& action) {
  world_->apply_action(action.data());
  world_->step();
}

void BipedalWalker::observe(Eigen::Ref<Eigen::VectorXd> obs) const {
  const b2Body& h = world_->hull();
  const b2Vec2 v = h.GetLinearVelocity();
  obs[0] = h.GetAngle();
  obs[1] = 2.0 * h.GetAngularVelocity() / kFps;
  obs[2] = 0.3 * v.x * (kViewportWidth / kScale) / kFps;
  obs[3] = 0.3 * v.y * (kViewportHeight / kScale) / kFps;
  for (int leg = 0; leg < 2; ++leg) {
    const b2RevoluteJoint& hip = world_->joint(2 * leg);
    const b2RevoluteJoint& knee = world_->joint(2 * leg + 1);
    double* o = obs.data() + 4 + 5 * leg;
    o[0] = hip.GetJointAngle();
    o[1] = hip.GetJointSpeed() / kSpeedHip;
    o[2] = knee.GetJointAngle() + 1.0;
    o[3] = knee.GetJointSpeed() / kSpeedKnee;
    o[4] = world_->foot_contact(leg) ? 1.0 : 0.0;
  }
  for (int i = 0; i < kLidarRays; ++i) obs[14 + i] = world_->lidar()[i];
}

}  // namespace koop::envs
