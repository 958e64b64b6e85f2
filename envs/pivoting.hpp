#pragma once
// The pivoting task of the paper's section V-C (the official PivotingEnv-v0): a pole held
// between two fingers of a gripper that turns in a horizontal plane. The policy sets the gripper's angular
// acceleration and the finger distance; tilting the gripper while the grip is loose lets the pole swing relative to
// the fingers, and squeezing holds it. The goal is the pole aligned with the gripper (θ = 0). Pure C++, no engine.

#include <limits>

#include "koop/envs/env.hpp"

namespace koop::envs {

/// Pivoting settings: the official model and its randomisation; `start_angle` fixes the start for the paper's
/// validation angles.
struct PivotingDef {
  int max_episode_steps = 1000;
  /// The pole's start angle (rad); NaN draws it from U(−72°, 72°) as the official reset does.
  double start_angle = std::numeric_limits<double>::quiet_NaN();
};

/// The model's constants (the official env's; Antonova et al. 2017 with the paper's stick rule).
struct PivotingModel {
  static constexpr double kPoleMass = 0.03;          ///< m (kg)
  static constexpr double kPoleInertia = 9e-5;       ///< I about the pole's centre (kg·m²)
  static constexpr double kPivotToCom = 0.095;       ///< r: finger contact to the pole's centre (m)
  static constexpr double kArmLength = 0.35;         ///< l: gripper joint to the finger contact (m)
  static constexpr double kRestDistance = 0.021;     ///< d0: finger distance with no grip force (m)
  static constexpr double kMinDistance = 0.017;      ///< the closest the fingers get (m)
  static constexpr double kStickDistance = 0.0185;   ///< d_min: below it the pole sticks (the paper's change)
  static constexpr double kViscous = 0.066 * 0.05;   ///< μv
  static constexpr double kCoulomb = 9.906 * 0.05;   ///< kμc before its per-episode ×U(0.9, 1.1)
  static constexpr double kSlipSpeed = 0.05;         ///< ε: below this relative speed (rad/s) the pole sticks
  static constexpr double kStaticPerMetre = 16;      ///< kγ: static-friction torque limit per metre of squeeze
  static constexpr double kDt = 0.01;                ///< one integration step per env step (s)
  static constexpr double kGripperRange = 7 * 3.14159265358979323846 / 18;  ///< ±70° (rad)
  static constexpr double kMaxAccel = 18;            ///< gripper acceleration bound (rad/s²)
  static constexpr double kMaxGripperSpeed = 2.1;    ///< above it the gripper is not accelerated further (rad/s)
  static constexpr int kLatencySteps = 50;           ///< the finger command's nominal delay (steps)
  static constexpr int kObserveEvery = 3;            ///< the pole angle is measured every 3rd step
  static constexpr double kTargetBand = 3 * 3.14159265358979323846 / 180;  ///< |θ| below 3° earns +1 per step
};

/// Observation [θ̃, 0, φ, φ̇, 0.02]: θ̃ is the pole angle measured every third step and held between, plus fresh
/// U(±1°) noise each step; the pole's rate and the finger distance are not observed (constant entries, as in the
/// official env). Action [a, b] in [−1, 1]²: gripper acceleration 18·a rad/s², commanded finger distance
/// 0.017 + 0.002·(b + 1) m, applied 37–85 steps after it is taken (garage's normalize() folded in, as the official training
/// used it). Reward −|θ|/(2π), plus 1 while |θ| < 3°. 1000-step episodes, no termination.
class Pivoting final : public Env {
 public:
  /// A pivoting task with the given settings.
  explicit Pivoting(const PivotingDef& def = {});

  /// The full state: pole angle and rate relative to the gripper, gripper angle and rate, finger distance.
  struct State {
    double theta = 0, omega = 0, phi = 0, phi_dot = 0, distance = PivotingModel::kRestDistance;
  };
  /// The current state.
  const State& state() const { return state_; }
  /// Sets the state directly (tests, constructed states); the episode continues from it.
  void set_state(const State& s) { state_ = s; }
  /// This episode's Coulomb friction coefficient kμc.
  double coulomb() const { return coulomb_; }
  /// This episode's finger latency: a command is applied once it has waited more than this many steps.
  int latency_steps() const { return latency_; }
  /// Steps in a row, up to now, that ended with |θ| < 3°.
  int steps_on_target() const { return on_target_; }
  /// True when the last second of the episode (100 steps) ended with |θ| < 3°: pivoted and held.
  std::optional<bool> success() const override;

  /// The gripper arm, the fingers and the pole, seen from above.
  Scene scene() const override;
  /// The dynamics and the finger actuator's latency alone (no observation, reward or checks).
  void step_physics_only(const Eigen::Ref<const Eigen::VectorXd>& action) override;

 private:
  void on_reset(Eigen::Ref<Eigen::VectorXd> obs) override;
  Transition on_step(const Eigen::VectorXd& action, Eigen::Ref<Eigen::VectorXd> obs) override;
  void integrate(double accel);
  void command_fingers(double distance);
  void observe(Eigen::Ref<Eigen::VectorXd> obs);

  PivotingDef def_;
  State state_;
  double coulomb_ = PivotingModel::kCoulomb;
  int latency_ = PivotingModel::kLatencySteps;
  bool command_pending_ = false;
  double commanded_distance_ = 0;
  int command_age_ = 0;
  int until_measured_ = 0;  // observations until the next measurement of the pole angle
  double measured_theta_ = 0;
  int on_target_ = 0;
};

}  // namespace koop::envs
