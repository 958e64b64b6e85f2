// BipedalWalker's lidar: ten rays from the hull, sweeping from straight down to 1.35 rad forward, each reporting
// the fraction of its 5.33 m length at which it first meets the terrain.

#include <algorithm>
#include <cmath>

#include "koop/envs/walker_constants.hpp"
#include "koop/envs/walker_world.hpp"

namespace koop::envs::walker {

namespace {

struct Ray {
  double px, py, dx, dy;  // origin and full-length direction: points p + t·d, t in [0, 1]
};

Ray lidar_ray(const b2Vec2& from, int i) {
  const double a = 1.5 * i / 10.0;
  return {from.x, from.y, std::sin(a) * kLidarRange, -std::cos(a) * kLidarRange};
}

/// Fraction at which the ray crosses segment a–b, if below `nearest` (two-sided, as Box2D's edges).
double hit_segment(const Ray& r, const b2Vec2& a, const b2Vec2& b, double nearest) {
  const double ex = b.x - a.x, ey = b.y - a.y;
  const double denom = r.dx * ey - r.dy * ex;
  if (denom == 0) return nearest;  // parallel
  const double ax = a.x - r.px, ay = a.y - r.py;
  const double t = (ax * ey - ay * ex) / denom;
  const double s = (ax * r.dy - ay * r.dx) / denom;
  return (t >= 0 && t < nearest && s >= 0 && s <= 1) ? t : nearest;
}

/// Fraction at which the ray enters the box, if below `nearest`; a ray starting inside sees nothing, as in Box2D.
double hit_box(const Ray& r, const b2AABB& box, double nearest) {
  double enter = -INFINITY, leave = INFINITY;
  const double p[2] = {r.px, r.py}, d[2] = {r.dx, r.dy};
  const double lo[2] = {box.lowerBound.x, box.lowerBound.y}, hi[2] = {box.upperBound.x, box.upperBound.y};
  for (int k = 0; k < 2; ++k) {
    if (d[k] == 0) {
      if (p[k] < lo[k] || p[k] > hi[k]) return nearest;
      continue;
    }
    const double t0 = (lo[k] - p[k]) / d[k], t1 = (hi[k] - p[k]) / d[k];
    enter = std::max(enter, std::min(t0, t1));
    leave = std::min(leave, std::max(t0, t1));
  }
  return (enter > 0 && enter <= leave && enter < nearest) ? enter : nearest;
}

/// Keeps the nearest terrain hit along a ray; walker parts (no terrain category bit) are filtered out.
class NearestGround final : public b2RayCastCallback {
 public:
  float ReportFixture(b2Fixture* fixture, const b2Vec2&, const b2Vec2&, float fraction) override {
    if ((fixture->GetFilterData().categoryBits & kTerrainCategory) == 0) return -1;
    nearest = fraction;
    return fraction;  // clip the ray here: later reports can only be nearer
  }
  float nearest = 1;
};

}  // namespace

void WalkerWorld::cast_lidar() {
  const b2Vec2 from = hull_->GetPosition();
  const int last_edge = static_cast<int>(ground_.size()) - 2;
  for (int i = 0; i < kLidarRays; ++i) {
    const Ray r = lidar_ray(from, i);
    double nearest = 1;
    // Rays point down and forward (dx ≥ 0), so the fraction grows with x: walk the edges under the ray from the
    // hull forward and stop once an edge starts beyond the nearest hit so far.
    int e = std::max(0, static_cast<int>(std::floor(r.px / kTerrainStep)) - 1);
    for (; e <= last_edge; ++e) {
      if (ground_[static_cast<std::size_t>(e) + 1].x < r.px) continue;
      if (ground_[static_cast<std::size_t>(e)].x > r.px + nearest * r.dx) break;
      nearest = hit_segment(r, ground_[static_cast<std::size_t>(e)], ground_[static_cast<std::size_t>(e) + 1], nearest);
    }
    for (const b2AABB& box : boxes_)
      if (box.upperBound.x >= r.px && box.lowerBound.x <= r.px + nearest * r.dx) nearest = hit_box(r, box, nearest);
    lidar_[i] = static_cast<float>(nearest);
  }
}

std::array<float, kLidarRays> WalkerWorld::cast_lidar_box2d() const {
  std::array<float, kLidarRays> out{};
  const b2Vec2 from = hull_->GetPosition();
  for (int i = 0; i < kLidarRays; ++i) {
    const Ray r = lidar_ray(from, i);
    NearestGround ray;
    world_->RayCast(&ray, from, b2Vec2(static_cast<float>(r.px + r.dx), static_cast<float>(r.py + r.dy)));
    out[i] = ray.nearest;
  }
  return out;
}

}  // namespace koop::envs::walker
