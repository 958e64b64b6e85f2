#pragma once
// Block insertion, the paper's Fig. 4(e) (the official Block2DBulletEnv-v0): a block
// pushed in a plane without gravity by forces along two prismatic joints, into a slot between static walls that is
// 0.5 mm wider than the block. Simulated with Bullet's btMultiBody in double precision, with pybullet's contact and
// solver settings; Bullet types stay in the .cpp.

#include <memory>

#include "koop/envs/env.hpp"

namespace koop::envs {

/// Block2D settings.
struct Block2DDef {
  int max_episode_steps = 200;
};

/// The task's geometry and constants (world frame, metres).
struct Block2DModel {
  static constexpr double kHalfX = 0.05, kHalfY = 0.04975, kHalfZ = 0.05;  ///< the block's half-extents
  static constexpr double kDensity = 1000;        ///< the importer's default: masses from volumes
  static constexpr double kGoalX = 0.4, kGoalY = -0.1;  ///< the slot's end: the block's centre when inserted
  static constexpr double kStartX = 0.1, kStartY = 0.2;  ///< the start before its per-episode shift
  static constexpr double kStartShiftX = 0.05, kStartShiftY = 0.1;  ///< start = (kStartX, kStartY) + u·shift, u ~ U[−1, 1]
  static constexpr double kMaxForce = 10;         ///< N per joint at |action| = 1
  static constexpr double kDt = 0.0165;           ///< pybullet_envs' time step (one solver step per env step)
  static constexpr double kBlockFriction = 0.5, kWallFriction = 0.1;  ///< combined by product: 0.05
  static constexpr double kInsertedTolerance = 1e-3;  ///< success: within 1 mm of the goal at the episode's end
};

/// Observation [x − 0.4, y + 0.1, ẋ, ẏ] (the position relative to the goal, then the velocity). Action [a, b] in
/// [−1, 1]²: forces 10·a and 10·b N on the x and y slides (garage's normalize() folded in, as the official training
/// used it). Reward 0.01·(−P(d) − 0.1|v|² − 0.001|f|²) with P(d) = |d|² + 2 ln(|d|² + 1e-5) − 2 ln 1e-5, and P
/// counted 10 times on the last step of the episode. The start is (0.1, 0.2) + u·(0.05, 0.1), u ~ U[−1, 1], at
/// rest. 200-step episodes; the last step sets terminated (the official env's own end, with its terminal cost).
class Block2D final : public Env {
 public:
  /// A block insertion task with its own Bullet world.
  explicit Block2D(const Block2DDef& def = {});
  ~Block2D() override;

  /// The block's centre (m) and velocity (m/s) in the plane.
  struct State {
    double x = 0, y = 0, x_dot = 0, y_dot = 0;
  };
  /// The current state.
  State state() const;
  /// Sets the state directly (tests, constructed states); the episode continues from it.
  void set_state(const State& s);
  /// The mass moved along x: the block and the x slide's tiny frame (kg).
  double mass_x() const;
  /// The block's mass (kg).
  double mass_y() const;
  /// The joint range of the x slide, then of the y slide (m), as the world's limit constraints hold them.
  std::array<double, 4> joint_ranges() const;
  /// The friction of the block's contact with a wall as Bullet combined it in the last step (NaN when it touches
  /// none).
  double contact_friction() const;
  /// The per-step reward at position error (dx, dy), velocity (vx, vy) and force (fx, fy) N; `last` counts the
  /// position term ten times.
  static double reward(double dx, double dy, double vx, double vy, double fx, double fy, bool last);
  /// True when the block is within 1 mm of the goal (inserted).
  std::optional<bool> success() const override;

  /// The walls, the slot's goal and the block, seen from above.
  Scene scene() const override;
  /// Applies the forces and runs Bullet's step alone.
  void step_physics_only(const Eigen::Ref<const Eigen::VectorXd>& action) override;

 private:
  struct Bullet;

  void on_reset(Eigen::Ref<Eigen::VectorXd> obs) override;
  Transition on_step(const Eigen::VectorXd& action, Eigen::Ref<Eigen::VectorXd> obs) override;
  void observe(Eigen::Ref<Eigen::VectorXd> obs) const;

  Block2DDef def_;
  std::unique_ptr<Bullet> bullet_;
};

}  // namespace koop::envs
