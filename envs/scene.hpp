#pragma once
// A drawing-library-free description of what an env looks like right now: filled or outlined polygons, circles
// and polylines in world coordinates, drawn in list order over a background, seen through a camera box. A renderer
// (tools/, a later issue) maps the camera box onto its image.

#include <variant>
#include <vector>

namespace koop::envs {

/// A colour with components in [0, 1]; alpha 0 means "not drawn".
struct Colour {
  double r = 0, g = 0, b = 0, a = 1;
};

/// "No fill" or "no outline".
inline constexpr Colour kNoColour{0, 0, 0, 0};

/// A point in world coordinates (metres; x right, y up as the renderer shows it).
struct Point {
  double x = 0, y = 0;
};

/// A closed polygon.
struct Polygon {
  std::vector<Point> points;
  Colour fill;
  Colour stroke = kNoColour;
};

/// A circle.
struct Circle {
  Point centre;
  double radius = 0;
  Colour fill;
  Colour stroke = kNoColour;
};

/// An open polyline of width `width` (world units).
struct Line {
  std::vector<Point> points;
  Colour colour;
  double width = 0.02;
};

/// Any of the shapes.
using Shape = std::variant<Polygon, Circle, Line>;

/// The world-coordinate rectangle the picture shows.
struct Camera {
  double x_min = -1, x_max = 1, y_min = -1, y_max = 1;
};

/// Everything a renderer needs for one frame.
struct Scene {
  Camera camera;
  Colour background{1, 1, 1, 1};
  std::vector<Shape> shapes;  ///< drawn in this order, later shapes on top
};

}  // namespace koop::envs
