#pragma once
// The Box2D side of BipedalWalker (internal to envs/): the world, the terrain body, hull, legs and motors, the
// contact flags and the lidar. bipedal_walker.cpp turns it into observations and rewards.

#include <box2d/box2d.h>

#include <array>
#include <optional>
#include <vector>

#include "koop/envs/rng.hpp"
#include "koop/envs/walker_terrain.hpp"

namespace koop::envs::walker {

inline constexpr int kLidarRays = 10;

class WalkerWorld final : public b2ContactListener {
 public:
  /// Builds a fresh world with new terrain and a walker at the start, pushed by a random horizontal force.
  void build(bool hardcore, EnvRng& rng);
  /// Sets the four motors from actions in [−1, 1] (hip0, knee0, hip1, knee1): speed sign, torque magnitude.
  void apply_action(const double* action);
  /// One world step of 1/50 s.
  void step();
  /// Casts the ten lidar rays from the hull against the terrain; fractions in [0, 1], 1 = nothing within range.
  /// Intersects the few ground edges and obstacle boxes under the rays directly (the terrain is static and ours).
  void cast_lidar();
  /// The same rays through Box2D's world ray cast, keeping the nearest terrain fixture; the reference that
  /// cast_lidar() is tested against.
  std::array<float, kLidarRays> cast_lidar_box2d() const;
  /// Translates hull and legs by (dx, dy).
  void move_walker(double dx, double dy);
  /// True when every body's position and velocity are finite.
  bool finite() const;

  /// The Box2D world (valid after build(), like the bodies below).
  b2World& world() { return *world_; }
  /// The hull body.
  const b2Body& hull() const { return *hull_; }
  /// The hull body, for setting its state directly.
  b2Body& hull() { return *hull_; }
  /// Leg part i: upper 0, lower 0, upper 1, lower 1.
  const b2Body& leg(int i) const { return *legs_[static_cast<std::size_t>(i)]; }
  /// Joint i: hip 0, knee 0, hip 1, knee 1.
  const b2RevoluteJoint& joint(int i) const { return *joints_[static_cast<std::size_t>(i)]; }
  /// The static body carrying every ground edge and obstacle.
  const b2Body& terrain_body() const { return *terrain_body_; }
  /// The track the terrain body was built from.
  const Terrain& terrain() const { return terrain_; }

  /// True once anything touched the hull.
  bool hull_touched() const { return game_over_; }
  /// Ground contact of lower leg 0 or 1.
  bool foot_contact(int foot) const { return foot_contact_[foot]; }
  /// The fractions from the last cast_lidar().
  const std::array<float, kLidarRays>& lidar() const { return lidar_; }

 private:
  void BeginContact(b2Contact* contact) override;
  void EndContact(b2Contact* contact) override;
  void build_terrain_body();
  void build_walker(EnvRng& rng);

  std::optional<b2World> world_;  // re-created per episode, so an episode depends only on its seed
  b2Body* terrain_body_ = nullptr;
  b2Body* hull_ = nullptr;
  std::array<b2Body*, 4> legs_{};
  std::array<b2RevoluteJoint*, 4> joints_{};
  Terrain terrain_;
  std::vector<b2Vec2> ground_;  // the terrain vertices as Box2D stores them (float)
  std::vector<b2AABB> boxes_;   // the obstacle boxes as Box2D stores them
  bool game_over_ = false;
  std::array<bool, 2> foot_contact_{};
  std::array<float, kLidarRays> lidar_{};
};

}  // namespace koop::envs::walker
