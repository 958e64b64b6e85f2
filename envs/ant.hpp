#pragma once
// pybullet's AntBulletEnv-v0 (pybullet_envs, ant.xml): a 182.2 kg four-legged robot, a sphere torso on a floating base
// with eight torque-driven hinges, on double-precision Bullet. Bullet stays in the .cpp files.

#include "koop/envs/locomotor.hpp"

namespace koop::envs {

/// Ant settings.
struct AntDef {
  int max_episode_steps = 1000;
};

/// Observation (28): the walker observation of locomotor.hpp with joints hip_1, ankle_1, hip_2, ankle_2, hip_3,
/// ankle_3, hip_4, ankle_4 (legs front left, front right, back left, back right) and the contacts of the four feet.
/// Action (8) in [−1, 1], 250 N·m each. Alive +1 while the torso is above 0.26 m; at or below it the reward is −1
/// and the episode terminates. The torso starts at z = 0.75 m, the joints at U(−0.1, 0.1) rad — outside the ankles'
/// ranges, which the limit constraints then only keep from going further out (envs/README.md).
class Ant final : public Locomotor {
 public:
  /// An ant with its own Bullet world.
  explicit Ant(const AntDef& def = {});

 private:
  double alive_bonus(double z, double pitch, const Eigen::VectorXd& feet_contact) const override;
};

}  // namespace koop::envs
