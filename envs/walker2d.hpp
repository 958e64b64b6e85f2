#pragma once
// pybullet's Walker2DBulletEnv-v0 (pybullet_data/mjcf/walker2d.xml, robot_locomotors.py Walker2D): a planar 23.7 kg
// biped of seven capsules, six torque-driven hinges, on double-precision Bullet. Bullet stays in the .cpp files.

#include "koop/envs/locomotor.hpp"

namespace koop::envs {

/// Walker2D settings.
struct Walker2DDef {
  int max_episode_steps = 1000;
};

/// Observation (22): the walker observation of locomotor.hpp with joints thigh, leg, foot, thigh_left, leg_left,
/// foot_left and the contacts of foot and foot_left. Action (6) in [−1, 1], peak torques 40, 40, 12, 40, 40, 12 N·m.
/// Alive +1 while the torso's centre is above 0.8 m and |pitch| < 1; otherwise −1 and the episode terminates. The
/// torso's centre starts at z = 1.25 m, the joints at U(−0.1, 0.1) rad.
class Walker2D final : public Locomotor {
 public:
  /// A walker with its own Bullet world.
  explicit Walker2D(const Walker2DDef& def = {});

 private:
  double alive_bonus(double z, double pitch, const Eigen::VectorXd& feet_contact) const override;
};

}  // namespace koop::envs
