#pragma once
// BipedalWalker on Box2D 2.4.1 (after Gymnasium's bipedal_walker.py): a hull on two two-segment legs with four torque-limited motors,
// walking a generated track to the finish line. Box2D types stay behind the pointer, so this header needs no Box2D.

#include <memory>

#include "koop/envs/env.hpp"
#include "koop/envs/walker_terrain.hpp"

namespace koop::envs {

namespace walker {
class WalkerWorld;
}

/// Walker settings.
struct BipedalWalkerDef {
  bool hardcore = false;       ///< stumps, stairs and pits between grass stretches
  int max_episode_steps = 0;   ///< 0 = the standard limit: 1600, or 2000 in hardcore mode
};

/// Observation (24): hull angle, 2·ω/50, 0.3·vx·20/50, 0.3·vy·(40/3)/50, then per leg hip angle, hip speed/4, knee
/// angle + 1, knee speed/6, foot contact (1/0), then 10 lidar fractions. Action (4) in [−1, 1]: hip0, knee0, hip1,
/// knee1, motor speed sign(a)·(4 or 6) rad/s with torque up to 80·|a|.
/// Reward: Δ(130·x/30 − 5·|hull angle|) − 0.028·Σ|a|; −100 instead when the hull touches the ground or x < 0,
/// which also terminates; reaching x > 88.67 m terminates without a bonus.
class BipedalWalker final : public Env {
 public:
  /// A walker with its own Box2D world.
  explicit BipedalWalker(const BipedalWalkerDef& def = {});
  ~BipedalWalker() override;

  /// The hull's pose and velocity in world units.
  struct Hull {
    double x = 0, y = 0, angle = 0, vx = 0, vy = 0, angular_velocity = 0;
  };
  /// The current hull state.
  Hull hull() const;
  /// True once anything touched the hull this episode.
  bool hull_touched() const;
  /// The current track.
  const walker::Terrain& terrain() const;
  /// Sets the hull's velocity directly (tests of the blow-up guard use a non-finite one).
  void set_hull_velocity(double vx, double vy);
  /// Moves the whole walker by (dx, dy), keeping its shape and velocities (tests of the track's ends).
  void move_walker(double dx, double dy);

  /// Sky, ground, obstacles, lidar rays, hull and legs; the camera follows the hull.
  Scene scene() const override;
  /// Sets the motors and runs Box2D's world step alone (no lidar, observation or reward).
  void step_physics_only(const Eigen::Ref<const Eigen::VectorXd>& action) override;

 private:
  void on_reset(Eigen::Ref<Eigen::VectorXd> obs) override;
  Transition on_step(const Eigen::VectorXd& action, Eigen::Ref<Eigen::VectorXd> obs) override;
  void observe(Eigen::Ref<Eigen::VectorXd> obs) const;
  double shaping() const;

  BipedalWalkerDef def_;
  std::unique_ptr<walker::WalkerWorld> world_;
  double prev_shaping_ = 0;
};

}  // namespace koop::envs
