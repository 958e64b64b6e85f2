// Locomotor::scene(): the robot's capsules and spheres over a checkered floor, seen from the side (planar robots)
// or obliquely from the left-behind and above with shadows on the floor (the ant, so that its legs' swing and lift
// both show). The camera follows
// the torso; the floor's 1 m tiles and the red line every 5 m show how far it has gone.

#include <algorithm>
#include <cmath>
#include <numbers>

#include "koop/envs/locomotor.hpp"
#include "koop/envs/locomotor_world.hpp"

namespace koop::envs {

namespace {

constexpr Colour kLocomotorSky{0.88, 0.92, 0.98, 1};
constexpr Colour kTileLight{0.82, 0.82, 0.78, 1}, kTileDark{0.68, 0.68, 0.64, 1};
constexpr Colour kMarker{0.85, 0.2, 0.15, 1};
constexpr Colour kShadow{0.5, 0.5, 0.48, 1};  // opaque: overlapping shadows must not darken each other
constexpr Colour kTorso{0.85, 0.55, 0.25, 1}, kLimbNear{0.55, 0.35, 0.2, 1}, kLimbFar{0.42, 0.27, 0.16, 1};

/// An orthographic view: screen x along `right`, screen y along `up`; `forward` points into the picture.
struct Projection {
  btVector3 right, up, forward;
  Point operator()(const btVector3& p) const { return {right.dot(p), up.dot(p)}; }
  double depth(const btVector3& p) const { return forward.dot(p); }
};

Projection side_view() { return {{1, 0, 0}, {0, 0, 1}, {0, 1, 0}}; }

/// Looking down by `elevation` from a point turned by `azimuth` from the −y side towards −x.
Projection oblique_view(double azimuth, double elevation) {
  const double ca = std::cos(azimuth), sa = std::sin(azimuth), ce = std::cos(elevation), se = std::sin(elevation);
  const btVector3 forward(sa * ce, ca * ce, -se), right(ca, -sa, 0);
  return {right, right.cross(forward), forward};
}

/// A shape with the depth it is sorted by (far ones are drawn first).
struct Layered {
  double depth;
  Shape shape;
};

/// The point under `p` on the floor.
btVector3 on_floor(const btVector3& p) { return {p.x(), p.y(), 0}; }

/// The capsules and spheres of body `i` (−1 = base) in world coordinates, projected; with `shadows`, also their
/// outlines dropped straight onto the floor (they show how high each part is).
void add_body(const locomotor::LocomotorWorld& w, const Projection& view, int i, const locomotor::Body& body,
              Colour colour, std::vector<Layered>& out, std::vector<Shape>* shadows) {
  const btTransform t = w.link_transform(i);
  const btVector3 com = w.com(i);
  auto world = [&](const Eigen::Vector3d& p) { return t * (btVector3(p.x(), p.y(), p.z()) - com); };
  for (const locomotor::Geom& g : body.geoms) {
    if (g.kind == locomotor::Geom::Kind::Sphere) {
      const btVector3 c = world(g.a);
      out.push_back({view.depth(c), Circle{view(c), g.radius, colour}});
      if (shadows) shadows->push_back(Circle{view(on_floor(c)), g.radius, kShadow});
      continue;
    }
    Eigen::Vector3d a = g.a, b = g.b;
    if (g.kind == locomotor::Geom::Kind::Capsule) {
      const Eigen::Vector3d along = Eigen::AngleAxisd(g.angle, g.axis.normalized()) * Eigen::Vector3d::UnitZ();
      a = g.a - g.half_length * along;
      b = g.a + g.half_length * along;
    }
    const btVector3 wa = world(a), wb = world(b);
    out.push_back({view.depth(0.5 * (wa + wb)), Line{{view(wa), view(wb)}, colour, 2 * g.radius}});
    if (shadows) shadows->push_back(Line{{view(on_floor(wa)), view(on_floor(wb))}, kShadow, 2 * g.radius});
  }
}

/// 1 m floor tiles around (cx, cy), and a red line across the floor every 5 m of x.
void add_floor(const Projection& view, double cx, double cy, int reach_x, int reach_y, std::vector<Shape>& out) {
  const int x0 = static_cast<int>(std::floor(cx)), y0 = static_cast<int>(std::floor(cy));
  for (int i = x0 - reach_x; i <= x0 + reach_x; ++i)
    for (int j = y0 - reach_y; j <= y0 + reach_y; ++j) {
      const btVector3 corners[4] = {{double(i), double(j), 0}, {i + 1.0, double(j), 0}, {i + 1.0, j + 1.0, 0},
                                    {double(i), j + 1.0, 0}};
      Polygon p{{}, ((i + j) % 2 == 0) ? kTileLight : kTileDark};
      for (const btVector3& c : corners) p.points.push_back(view(c));
      out.push_back(std::move(p));
    }
  for (int i = x0 - reach_x; i <= x0 + reach_x + 1; ++i) {
    if (i % 5 != 0) continue;
    const btVector3 a(i, y0 - reach_y, 0), b(i, y0 + reach_y + 1, 0);
    out.push_back(Line{{view(a), view(b)}, kMarker, 0.03});
  }
}

}  // namespace

Scene Locomotor::scene() const {
  const locomotor::LocomotorWorld& w = *world_;
  const locomotor::Robot& robot = w.robot();
  const bool side = view_ == View::Side;
  const Projection view = side ? side_view() : oblique_view(30 * std::numbers::pi / 180, 20 * std::numbers::pi / 180);
  const btVector3 torso = w.link_transform(robot.torso).getOrigin();

  Scene s;
  s.background = kLocomotorSky;
  const Point centre = view(btVector3(torso.x(), torso.y(), side ? 0.0 : torso.z()));
  // 3:2 boxes, the default frame shape; the side view keeps the floor line fixed on screen.
  if (side)
    s.camera = {centre.x - 1.5, centre.x + 1.5, -0.4, 1.6};
  else
    s.camera = {centre.x - 2.1, centre.x + 2.1, centre.y - 1.2, centre.y + 1.6};

  if (side) {
    // The floor seen edge-on: a band of alternating 1 m stripes under z = 0.
    for (int i = static_cast<int>(std::floor(torso.x())) - 3; i <= static_cast<int>(std::floor(torso.x())) + 3; ++i) {
      s.shapes.push_back(Polygon{{{double(i), 0}, {i + 1.0, 0}, {i + 1.0, -0.4}, {double(i), -0.4}},
                                 (i % 2 == 0) ? kTileLight : kTileDark});
      if (i % 5 == 0) s.shapes.push_back(Line{{{double(i), 0}, {double(i), -0.4}}, kMarker, 0.03});
    }
  } else {
    add_floor(view, torso.x(), torso.y(), 5, 4, s.shapes);
  }

  std::vector<Layered> robot_shapes;
  std::vector<Shape>* shadows = side ? nullptr : &s.shapes;  // drawn over the floor, under the robot
  if (robot.floating_base) add_body(w, view, -1, robot.base, kTorso, robot_shapes, shadows);
  for (std::size_t i = 0; i < robot.bodies.size(); ++i) {
    const int index = static_cast<int>(i);
    // Side views draw the far limbs darker than the near ones.
    const bool is_torso = index == robot.torso;
    const bool back = robot.bodies[i].far_side;
    const std::size_t first = robot_shapes.size();
    add_body(w, view, index, robot.bodies[i], is_torso ? kTorso : (side && back ? kLimbFar : kLimbNear), robot_shapes,
             shadows);
    // Seen from the side every part is at depth 0: the far limbs go behind the rest.
    if (side && back)
      for (std::size_t k = first; k < robot_shapes.size(); ++k) robot_shapes[k].depth += 1;
  }
  std::stable_sort(robot_shapes.begin(), robot_shapes.end(),
                   [](const Layered& a, const Layered& b) { return a.depth > b.depth; });
  for (Layered& l : robot_shapes) s.shapes.push_back(std::move(l.shape));
  return s;
}

}  // namespace koop::envs
