// BipedalWalker::scene(): the picture of the walker's world as plain shapes.

#include <cmath>

#include "koop/envs/bipedal_walker.hpp"
#include "koop/envs/walker_constants.hpp"
#include "koop/envs/walker_world.hpp"

namespace koop::envs {

using namespace walker;

namespace {

constexpr Colour kWalkerSky{0.843, 0.843, 1.0, 1};
constexpr Colour kGrassLight{0.3, 1.0, 0.3, 1}, kGrassDark{0.3, 0.8, 0.3, 1};
constexpr Colour kObstacle{1, 1, 1, 1}, kObstacleEdge{0.6, 0.6, 0.6, 1};
constexpr Colour kHullFill{0.5, 0.2, 0.9, 1}, kHullEdge{0.3, 0.3, 0.5, 1};
constexpr Colour kLidar{1, 0, 0, 1};
constexpr Colour kFlagPole{0, 0, 0, 1}, kFlag{0.9, 0.2, 0, 1};

/// The polygon fixtures of `body` in world coordinates.
void add_body(const b2Body& body, Colour fill, Colour stroke, std::vector<Shape>& out) {
  for (const b2Fixture* f = body.GetFixtureList(); f; f = f->GetNext()) {
    if (f->GetType() != b2Shape::e_polygon) continue;
    const auto* poly = static_cast<const b2PolygonShape*>(f->GetShape());
    Polygon p{{}, fill, stroke};
    for (int k = 0; k < poly->m_count; ++k) {
      const b2Vec2 w = body.GetWorldPoint(poly->m_vertices[k]);
      p.points.push_back({w.x, w.y});
    }
    out.push_back(std::move(p));
  }
}

/// A flag on a pole standing on the ground at x.
void add_flag(double x, double ground, std::vector<Shape>& out) {
  const double top = ground + 50 / kScale;
  out.push_back(Line{{{x, ground}, {x, top}}, kFlagPole, 1.5 / kScale});
  out.push_back(Polygon{{{x, top}, {x, top - 10 / kScale}, {x + 25 / kScale, top - 5 / kScale}}, kFlag, kFlagPole});
}

}  // namespace

Scene BipedalWalker::scene() const {
  Scene s;
  s.background = kWalkerSky;
  const b2Body& hull = world_->hull();
  const double view_w = kViewportWidth / kScale, view_h = kViewportHeight / kScale;
  // The camera keeps the hull a fifth of the way in from the left edge.
  const double left = hull.GetPosition().x - view_w / 5;
  s.camera = {left, left + view_w, 0, view_h};

  const Terrain& t = world_->terrain();
  for (std::size_t i = 0; i + 1 < t.x.size(); ++i) {
    if (t.x[i + 1] < left || t.x[i] > left + view_w) continue;
    s.shapes.push_back(Polygon{{{t.x[i], t.y[i]}, {t.x[i + 1], t.y[i + 1]}, {t.x[i + 1], 0}, {t.x[i], 0}},
                               i % 2 == 0 ? kGrassLight : kGrassDark});
  }
  for (const auto& quad : t.obstacles) {
    if (quad[1].x < left || quad[0].x > left + view_w) continue;
    s.shapes.push_back(Polygon{{quad.begin(), quad.end()}, kObstacle, kObstacleEdge});
  }
  add_flag(kTerrainStep * 3, kTerrainHeight, s.shapes);
  add_flag(kFinishX, t.y[static_cast<std::size_t>(kTerrainLength - kTerrainGrass)], s.shapes);

  // Lidar rays up to their hit points.
  const b2Vec2 from = hull.GetPosition();
  for (int i = 0; i < kLidarRays; ++i) {
    const double a = 1.5 * i / 10.0, reach = world_->lidar()[i] * kLidarRange;
    s.shapes.push_back(Line{{{from.x, from.y}, {from.x + std::sin(a) * reach, from.y - std::cos(a) * reach}}, kLidar,
                            1.0 / kScale});
  }

  // Far leg first so the near one is drawn over it; legs darken from side 0 to side 1.
  for (int side = 1; side >= 0; --side) {
    const double shade = (side == 0 ? -1 : 1) / 10.0;
    const Colour fill{0.6 - shade, 0.3 - shade, 0.5 - shade, 1}, edge{0.4 - shade, 0.2 - shade, 0.3 - shade, 1};
    add_body(world_->leg(2 * side), fill, edge, s.shapes);
    add_body(world_->leg(2 * side + 1), fill, edge, s.shapes);
  }
  add_body(hull, kHullFill, kHullEdge, s.shapes);
  return s;
}

}  // namespace koop::envs
