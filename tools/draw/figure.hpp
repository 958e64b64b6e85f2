#pragma once
// A line chart laid out and drawn with cairo: ticks at 1-2-5 steps with a light grid, labelled axes, a title,
// lines with optional shaded bands (spread over seeds), and a legend in a corner the data leaves free (or in
// rows above the plot when no corner is free).

#include <cairo.h>

#include <string>
#include <vector>

#include "tools/draw/ticks.hpp"

namespace koop::draw {

/// A colour with components in [0, 1].
struct Rgb {
  double r = 0, g = 0, b = 0;
};

/// One curve of the chart.
struct Series {
  std::string label;
  Rgb colour;
  std::vector<double> x, y;       ///< the line, in x order
  std::vector<double> low, high;  ///< a shaded band around the line at the same x (both empty: no band)
};

/// What the chart shows; the layout is derived from it and the picture size.
struct Figure {
  std::string title, x_label, y_label;
  TickStyle x_style = TickStyle::Plain, y_style = TickStyle::Plain;
  std::vector<Series> series;
};

/// The i-th colour of a colour-blind-safe palette (Okabe and Ito), repeating after eight.
Rgb palette_colour(std::size_t i);

/// Draws `figure` filling a width x height area of `cr` (white background); text scales with the size.
void draw_figure(cairo_t* cr, double width, double height, const Figure& figure);

}  // namespace koop::draw
