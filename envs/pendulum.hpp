#pragma once
// The classic torque-limited pendulum swing-up: a 1 m, 1 kg rod on a motor, upright at theta = 0.

#include <string>

#include "koop/envs/env.hpp"

namespace koop::envs {

/// What a step costs (the reward is its negative).
enum class PendulumCost {
  Classic,    ///< θ² + 0.1θ̇² + 0.001u², θ wrapped (Gymnasium's Pendulum)
  Quadratic,  ///< ½[(cos θ − 1)² + sin²θ + 0.1θ̇² + 0.001u²]: the quadratic cost of locuslab/mpc.pytorch's pendulum
};

/// Pendulum settings; the defaults are the classic task.
struct PendulumDef {
  std::string name = "Pendulum";  ///< the spec's name (the registry's name for these settings)
  double gravity = 10.0;
  double mass = 1.0;
  double length = 1.0;
  double dt = 0.05;
  double max_torque = 2.0;  ///< action bound (N·m)
  double max_speed = 8.0;   ///< angular speed is clipped to ±max_speed (rad/s); infinity: never clipped
  PendulumCost cost = PendulumCost::Classic;
  int max_episode_steps = 200;
};

/// The settings of the pendulum in Amos et al.'s differentiable MPC (locuslab/mpc.pytorch, mpc/env_dx/pendulum.py):
/// the same dynamics, parameters, step and torque bound, no speed clip, the quadratic cost, 100-step episodes.
PendulumDef mpc_pendulum_def();

/// The cost of torque u in state (θ, θ̇) under `def` (the reward of that step is its negative).
double pendulum_cost(const PendulumDef& def, double theta, double theta_dot, double u);

/// One integration step of (θ, θ̇) under torque u (clipped to ±max_torque): semi-implicit Euler.
void pendulum_step(const PendulumDef& def, double& theta, double& theta_dot, double u);

/// Observation [cos θ, sin θ, θ̇]; action [torque] in [−max_torque, max_torque]; reward −pendulum_cost of the
/// state before the step (classic: −(θ² + 0.1θ̇² + 0.001u²), θ wrapped to [−π, π)); reset θ ~ U(−π, π),
/// θ̇ ~ U(−1, 1); never terminates.
class Pendulum final : public Env {
 public:
  /// A pendulum with the given settings.
  explicit Pendulum(const PendulumDef& def = {});

  /// The angle (rad from upright, unwrapped).
  double angle() const { return theta_; }
  /// The angular velocity (rad/s).
  double angular_velocity() const { return theta_dot_; }
  /// Sets the state directly (tests, constructed states); the episode continues from it.
  void set_state(double theta, double theta_dot);

  /// The pivot, the rod and the applied torque's direction.
  Scene scene() const override;
  /// The settings it was made with.
  const PendulumDef& def() const { return def_; }
  /// The integration step alone.
  void step_physics_only(const Eigen::Ref<const Eigen::VectorXd>& action) override;

 private:
  void on_reset(Eigen::Ref<Eigen::VectorXd> obs) override;
  Transition on_step(const Eigen::VectorXd& action, Eigen::Ref<Eigen::VectorXd> obs) override;
  void integrate(double torque);
  void observe(Eigen::Ref<Eigen::VectorXd> obs) const;

  PendulumDef def_;
  double theta_ = 0, theta_dot_ = 0, last_torque_ = 0;
};

/// x wrapped into [−π, π).
double wrap_angle(double x);

}  // namespace koop::envs
