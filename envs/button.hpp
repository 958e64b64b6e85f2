#pragma once
// Fabric buttoning, the paper's Fig. 4(f) (DEDO's Button task, version 1, as the official ButtonSimpleBulletEnv-v1
// wraps it): a cloth flap hinged on a torso is to be pulled by two corner anchors so that
// its two holes go over two buttons. Bullet's deformable world (btDeformableMultiBodyDynamicsWorld) in double
// precision, with DEDO's cloth, contact and solver settings; Bullet types stay in the .cpp.

#include <array>
#include <memory>

#include "koop/envs/env.hpp"

namespace koop::envs {

/// Button settings.
struct ButtonDef {
  int max_episode_steps = 200;
  /// DEDO's own episode end at the last step as well: the anchors go unpowered (still holding their corners), the
  /// cloth settles for 1 s, and 400 times the reward there is added. Off by default: under the official 200-step
  /// time limit it never runs (§0.4); an episode that ends early (an anchor leaves the workspace) always gets it, as
  /// in DEDO.
  bool release_at_end = false;
};

/// The task's constants.
struct ButtonModel {
  static constexpr double kDt = 0.002;             ///< one Bullet step (500 Hz)
  static constexpr int kSubsteps = 8;              ///< Bullet steps per env step (0.016 s)
  static constexpr double kMaxAnchorSpeed = 10;    ///< commanded anchor speed at |action| = 1 (m/s)
  static constexpr double kControlGain = 50;       ///< anchor force per unit speed error (N·s/m)
  static constexpr double kMaxAnchorForce = 10;    ///< per axis (N)
  static constexpr double kAnchorMass = 0.1, kAnchorRadius = 0.05;
  static constexpr double kWorkspace = 20;         ///< positions beyond ±20 m end the episode (DEDO's box)
  static constexpr double kVelocityScale = 20;     ///< observed velocities are divided by this
  static constexpr int kReleaseSubsteps = 500;     ///< DEDO's final settling (1 s, anchors unpowered) after an early end
  static constexpr double kSuccessDistance = 0.125;  ///< success: mean hole-to-goal distance below this (m)
  static constexpr double kClothMass = 1.0;
};

/// Observation (12): both anchors' positions (m) and velocities ÷ 20. Action [v0, v1] in [−1, 1]⁶: the anchors'
/// target velocities, ×10 m/s, reached by a force of 50·(target − v) clipped to ±10 N per axis before each of the
/// 8 substeps. Reward −(mean distance of the two holes' centres to their goals) ÷ 20 per step. 200-step episodes;
/// an anchor leaving the ±20 m box (or a velocity component beyond ±20 m/s) ends the episode as DEDO does: that
/// step's reward ×(200 − t), then a second with the anchors unpowered and 400× the settled reward. A cloth node that
/// turns non-finite or runs away (100 m out, 1000 m/s) ends the episode flagged as a physics error, with DEDO's
/// reward for a lost cloth, −800.
class Button final : public Env {
 public:
  /// A Button task; its Bullet world is built at each reset.
  explicit Button(const ButtonDef& def = {});
  ~Button() override;

  /// The cloth's node count.
  int node_count() const;
  /// The sum of the cloth's node masses (kg).
  double cloth_mass() const;
  /// The cloth's face-node self-contacts at the last Bullet step (diagnostics: where self-collision starts).
  int self_contacts() const;
  /// Node i's position (m).
  Eigen::Vector3d node_position(int i) const;
  /// Sets node i's velocity (tests: a blown-up node, constructed states); the episode continues from it.
  void set_node_velocity(int i, const Eigen::Vector3d& v);
  /// Sets anchor a's velocity (tests, constructed states); the episode continues from it.
  void set_anchor_velocity(int a, const Eigen::Vector3d& v);
  /// The centre of hole h (0: A, 1: B): the mean of its 12 boundary nodes.
  Eigen::Vector3d hole_centre(int h) const;
  /// The goal of hole h: the point on the torso below its button.
  static Eigen::Vector3d goal(int h);
  /// Anchor a's position (m).
  Eigen::Vector3d anchor_position(int a) const;
  /// Anchor a's velocity (m/s).
  Eigen::Vector3d anchor_velocity(int a) const;
  /// The reward of the current state: −(mean hole-to-goal distance) ÷ 20.
  double state_reward() const;
  /// True when the holes' mean distance to their goals is below 12.5 cm (DEDO's is_success).
  std::optional<bool> success() const override;

  /// The torso, the buttons, the anchors and the cloth as a shaded mesh, seen obliquely from the front left.
  Scene scene() const override;
  /// The anchor forces and the 8 Bullet steps alone.
  void step_physics_only(const Eigen::Ref<const Eigen::VectorXd>& action) override;

 private:
  struct Bullet;

  void on_reset(Eigen::Ref<Eigen::VectorXd> obs) override;
  Transition on_step(const Eigen::VectorXd& action, Eigen::Ref<Eigen::VectorXd> obs) override;
  /// Writes the observation; false if an entry left its bound (the entries are clipped).
  bool observe(Eigen::Ref<Eigen::VectorXd> obs) const;
  /// True while every node is finite and has not run away.
  bool cloth_sane() const;
  /// DEDO's end: 1 s with the anchors unpowered; returns 400 × the reward then (−800 if the cloth blew up).
  double release();

  ButtonDef def_;
  std::unique_ptr<Bullet> bullet_;
};

}  // namespace koop::envs
