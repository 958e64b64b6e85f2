#pragma once
// The cart-pole of pybullet's InvertedPendulumBulletEnv and InvertedPendulumSwingupBulletEnv:
// a capsule cart on a [−1, 1] m slider pushed by up to 100 N, carrying a free 0.6 m pole, simulated with Bullet's
// btMultiBody in double precision. Bullet types stay in the .cpp, so including this header needs no Bullet.

#include <memory>

#include "koop/envs/env.hpp"

namespace koop::envs {

/// Cart-pole settings; the defaults are the balancing task.
struct InvertedPendulumDef {
  bool swingup = false;        ///< start hanging down, reward cos θ, never terminate
  int max_episode_steps = 1000;
};

/// Observation [x, ẋ, cos θ, sin θ, θ̇] (θ = 0 upright); action [a] in [−1, 1], slider force 100·a N.
/// Balance: reward +1 per step, terminated when |θ| > 0.2 rad, reset θ ~ U(−0.1, 0.1).
/// Swing-up: reward cos θ, no termination, reset θ = 3.1415 + U(−0.1, 0.1). Both: x = ẋ = θ̇ = 0 at reset.
class InvertedPendulum final : public Env {
 public:
  /// A cart-pole with its own Bullet world.
  explicit InvertedPendulum(const InvertedPendulumDef& def = {});
  ~InvertedPendulum() override;

  /// Slider position (m) and velocity (m/s), hinge angle (rad, unwrapped) and angular velocity (rad/s).
  struct State {
    double x = 0, x_dot = 0, theta = 0, theta_dot = 0;
  };
  /// The current joint state.
  State state() const;
  /// Sets the joint state directly (tests, constructed states); the episode continues from it.
  void set_state(const State& s);
  /// The cart's mass (kg), from its capsule's volume at density 1000.
  double cart_mass() const;
  /// The pole's mass (kg), from its capsule's volume at density 1000.
  double pole_mass() const;
  /// The pole's moment of inertia about its centre of mass, around the hinge axis (kg·m²).
  double pole_inertia() const;

  /// The rail, the cart and the pole in the x–z plane.
  Scene scene() const override;
  /// Applies the force and runs Bullet's step alone.
  void step_physics_only(const Eigen::Ref<const Eigen::VectorXd>& action) override;

 private:
  struct Bullet;

  void on_reset(Eigen::Ref<Eigen::VectorXd> obs) override;
  Transition on_step(const Eigen::VectorXd& action, Eigen::Ref<Eigen::VectorXd> obs) override;
  void observe(Eigen::Ref<Eigen::VectorXd> obs) const;

  InvertedPendulumDef def_;
  std::unique_ptr<Bullet> bullet_;
};

}  // namespace koop::envs
