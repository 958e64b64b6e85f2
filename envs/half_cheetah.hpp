#pragma once
// pybullet's HalfCheetahBulletEnv-v0 (pybullet_envs, half_cheetah.xml): a planar 38.2 kg cheetah of nine capsules on a floor,
// six torque-driven hinges, never terminated, on double-precision Bullet. Bullet stays in the .cpp files.

#include "koop/envs/locomotor.hpp"

namespace koop::envs {

/// HalfCheetah settings.
struct HalfCheetahDef {
  int max_episode_steps = 1000;
};

/// Observation (26): the walker observation of locomotor.hpp with joints bthigh, bshin, bfoot, fthigh, fshin, ffoot
/// and contacts of ffoot, fshin, fthigh, bfoot, bshin, bthigh. Action (6) in [−1, 1], peak torques 108, 81, 54, 126,
/// 54, 27 N·m. Alive +1 while |pitch| < 1 and neither shin nor thigh touched the floor in the previous step, else −1
/// (the episode goes on). The torso starts at z = 0.7 m, the joints at U(−0.1, 0.1) rad.
class HalfCheetah final : public Locomotor {
 public:
  /// A cheetah with its own Bullet world.
  explicit HalfCheetah(const HalfCheetahDef& def = {});

 private:
  double alive_bonus(double z, double pitch, const Eigen::VectorXd& feet_contact) const override;
};

}  // namespace koop::envs
