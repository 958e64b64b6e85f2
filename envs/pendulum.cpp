#include "koop/envs/pendulum.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace koop::envs {

namespace {

EnvSpec pendulum_spec(const PendulumDef& d) {
  EnvSpec s;
  s.name = d.name;
  s.obs_dim = 3;
  s.act_dim = 1;
  s.obs_high = Eigen::VectorXd{{1.0, 1.0, d.max_speed}};
  s.obs_low = -s.obs_high;
  s.act_low = constant_bounds(1, -d.max_torque);
  s.act_high = constant_bounds(1, d.max_torque);
  s.max_episode_steps = d.max_episode_steps;
  s.dt = d.dt;
  return s;
}

}  // namespace

double wrap_angle(double x) {
  constexpr double pi = std::numbers::pi, two_pi = 2 * std::numbers::pi;
  // floor instead of fmod: several times faster, and this runs on every step's reward.
  const double r = x - two_pi * std::floor((x + pi) / two_pi);
  return r >= pi ? r - two_pi : r;  // rounding can land exactly on pi
}

PendulumDef mpc_pendulum_def() {
  PendulumDef d;  // g 10, m 1, l 1, dt 0.05, |u| <= 2: mpc.pytorch's values, which are also the classic task's
  d.name = "MpcPendulum";
  d.max_speed = INFINITY;
  d.cost = PendulumCost::Quadratic;
  d.max_episode_steps = 100;
  return d;
}

double pendulum_cost(const PendulumDef& d, double theta, double theta_dot, double u) {
  if (d.cost == PendulumCost::Classic) {
    const double th = wrap_angle(theta);
    return th * th + 0.1 * theta_dot * theta_dot + 0.001 * u * u;
  }
  // mpc.pytorch's QuadCost ½τᵀCτ + pᵀτ over τ = (cos θ, sin θ, θ̇, u), C = diag(1, 1, 0.1, 0.001), p = (−1, 0, 0, 0),
  // plus the constant ½ that makes the goal (upright, at rest) cost 0.
  const double c = std::cos(theta) - 1, s = std::sin(theta);
  return 0.5 * (c * c + s * s + 0.1 * theta_dot * theta_dot + 0.001 * u * u);
}

void pendulum_step(const PendulumDef& d, double& theta, double& theta_dot, double u) {
  const double torque = std::clamp(u, -d.max_torque, d.max_torque);
  // Semi-implicit Euler: the new speed moves the angle, as in the classic task and mpc.pytorch.
  const double accel = 3 * d.gravity / (2 * d.length) * std::sin(theta) + 3.0 / (d.mass * d.length * d.length) * torque;
  theta_dot = std::clamp(theta_dot + accel * d.dt, -d.max_speed, d.max_speed);
  theta += theta_dot * d.dt;
}

Pendulum::Pendulum(const PendulumDef& def) : Env(pendulum_spec(def)), def_(def) {
  if (!(def.mass > 0 && def.length > 0 && def.dt > 0 && def.max_torque > 0 && def.max_speed > 0))
    throw EnvError("Pendulum: mass, length, dt, max_torque and max_speed must be positive");
  if (!(std::isfinite(def.gravity) && std::isfinite(def.mass) && std::isfinite(def.length) && std::isfinite(def.dt) &&
        std::isfinite(def.max_torque)))
    throw EnvError("Pendulum: gravity, mass, length, dt and max_torque must be finite");
}

void Pendulum::set_state(double theta, double theta_dot) {
  theta_ = theta;
  theta_dot_ = theta_dot;
}

void Pendulum::on_reset(Eigen::Ref<Eigen::VectorXd> obs) {
  theta_ = rng().uniform(-std::numbers::pi, std::numbers::pi);
  theta_dot_ = rng().uniform(-1.0, 1.0);
  last_torque_ = 0;
  observe(obs);
}

void Pendulum::integrate(double torque) {
  pendulum_step(def_, theta_, theta_dot_, torque);
  last_torque_ = torque;
}

Env::Transition Pendulum::on_step(const Eigen::VectorXd& action, Eigen::Ref<Eigen::VectorXd> obs) {
  const double u = action[0];
  Transition t;
  t.reward = -pendulum_cost(def_, theta_, theta_dot_, u);
  integrate(u);
  t.physics_error = !std::isfinite(theta_) || !std::isfinite(theta_dot_);
  observe(obs);
  return t;
}

void Pendulum::step_physics_only(const Eigen::Ref<const Eigen::VectorXd>& action) { integrate(action[0]); }

void Pendulum::observe(Eigen::Ref<Eigen::VectorXd> obs) const {
  obs[0] = std::cos(theta_);
  obs[1] = std::sin(theta_);
  obs[2] = theta_dot_;
}

Scene Pendulum::scene() const {
  Scene s;
  s.camera = {-2.2, 2.2, -2.2, 2.2};
  // The rod points along (−sin θ, cos θ): straight up at θ = 0, counter-clockwise for positive θ.
  const double ux = -std::sin(theta_), uy = std::cos(theta_), half_width = 0.1, len = def_.length;
  const double nx = -uy * half_width, ny = ux * half_width;
  s.shapes.push_back(Polygon{{{nx, ny}, {ux * len + nx, uy * len + ny}, {ux * len - nx, uy * len - ny}, {-nx, -ny}},
                             {0.8, 0.3, 0.3, 1},
                             {0.5, 0.15, 0.15, 1}});
  s.shapes.push_back(Circle{{ux * len, uy * len}, half_width, {0.8, 0.3, 0.3, 1}});
  s.shapes.push_back(Circle{{0, 0}, 0.05, {0, 0, 0, 1}});
  // The torque as an arc around the pivot whose length grows with |u|, pointing the way it turns.
  const double sweep = std::clamp(last_torque_ / def_.max_torque, -1.0, 1.0) * std::numbers::pi * 0.75;
  if (std::abs(sweep) > 1e-3) {
    Line arc{{}, {0.2, 0.2, 0.2, 1}, 0.03};
    const double start = std::atan2(uy, ux);
    for (int i = 0; i <= 16; ++i) {
      const double a = start + sweep * i / 16.0;
      arc.points.push_back({0.35 * std::cos(a), 0.35 * std::sin(a)});
    }
    s.shapes.push_back(std::move(arc));
  }
  return s;
}

}  // namespace koop::envs
