#pragma once
// Maps of a function over a 2D grid, drawn side by side with cairo: each panel its values as colours (viridis),
// its axes with 1-2-5 ticks, a title, and a colour bar of the panel's value range.

#include <cairo.h>

#include <string>
#include <vector>

#include "koop/core/eigen.hpp"

namespace koop::draw {

/// One map: values(i, j) at x = x_lo + (x_hi − x_lo)(i + ½)/rows and y likewise over columns (cell centres).
struct Heatmap {
  std::string title;
  Eigen::MatrixXd values;
  double x_lo = 0, x_hi = 1, y_lo = 0, y_hi = 1;
  std::string bar_label;  ///< under the colour bar
};

/// Several maps that share axis labels, one panel each from left to right.
struct HeatmapFigure {
  std::string title, x_label, y_label;
  std::vector<Heatmap> maps;
};

/// The viridis colour of t in [0, 1] (clamped), as r, g, b in [0, 1].
void viridis(double t, double& r, double& g, double& b);

/// Draws `figure` filling a width x height area of `cr` (white background); throws koop::Error on an empty map.
void draw_heatmaps(cairo_t* cr, double width, double height, const HeatmapFigure& figure);

}  // namespace koop::draw
