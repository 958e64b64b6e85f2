#pragma once
// pybullet's HopperBulletEnv-v0 (pybullet_data/mjcf/hopper.xml, robot_locomotors.py Hopper): a planar 15.8 kg
// one-legged hopper of four capsules and three torque-driven hinges, on double-precision Bullet.

#include "koop/envs/locomotor.hpp"

namespace koop::envs {

/// Hopper settings.
struct HopperDef {
  int max_episode_steps = 1000;
};

/// Observation (15): the walker observation of locomotor.hpp with joints thigh, leg, foot and the contact of foot.
/// Action (3) in [−1, 1], peak torques 75 N·m each (power 0.75, power_coef 100). Alive +1 while the torso's centre
/// is above 0.8 m and |pitch| < 1; otherwise −1 and the episode terminates. The torso's centre starts at z = 1.25 m,
/// the joints at U(−0.1, 0.1) rad.
class Hopper final : public Locomotor {
 public:
  /// A hopper with its own Bullet world.
  explicit Hopper(const HopperDef& def = {});

 private:
  double alive_bonus(double z, double pitch, const Eigen::VectorXd& feet_contact) const override;
};

}  // namespace koop::envs
