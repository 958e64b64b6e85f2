#include "tools/draw/heatmap.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>

#include <fmt/format.h>

#include "koop/core/error.hpp"
#include "tools/draw/text.hpp"
#include "tools/draw/ticks.hpp"

namespace koop::draw {

namespace {

// Viridis at nine evenly spaced stops (matplotlib's table sampled at 0, 1/8, ..., 1), linear between them.
constexpr std::array<std::array<double, 3>, 9> kViridis = {{{0.267, 0.005, 0.329},
                                                             {0.279, 0.175, 0.483},
                                                             {0.230, 0.322, 0.546},
                                                             {0.173, 0.449, 0.558},
                                                             {0.128, 0.567, 0.551},
                                                             {0.153, 0.680, 0.504},
                                                             {0.369, 0.789, 0.383},
                                                             {0.678, 0.864, 0.190},
                                                             {0.993, 0.906, 0.144}}};

/// The map's cells as an image surface, one pixel per cell, x to the right and y upwards.
cairo_surface_t* cells_image(const Eigen::MatrixXd& v, double lo, double hi) {
  const int w = static_cast<int>(v.rows()), h = static_cast<int>(v.cols());
  cairo_surface_t* img = cairo_image_surface_create(CAIRO_FORMAT_RGB24, w, h);
  cairo_surface_flush(img);
  unsigned char* data = cairo_image_surface_get_data(img);
  const int stride = cairo_image_surface_get_stride(img);
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) {
      double r, g, b;
      viridis(hi > lo ? (v(i, j) - lo) / (hi - lo) : 0.5, r, g, b);
      auto* px = reinterpret_cast<std::uint32_t*>(data + static_cast<std::ptrdiff_t>(h - 1 - j) * stride) + i;
      *px = (static_cast<std::uint32_t>(r * 255 + 0.5) << 16) | (static_cast<std::uint32_t>(g * 255 + 0.5) << 8) |
            static_cast<std::uint32_t>(b * 255 + 0.5);
    }
  cairo_surface_mark_dirty(img);
  return img;
}

/// Paints `img` stretched over the box without smoothing, so cells stay cells.
void paint_image(cairo_t* cr, cairo_surface_t* img, double x, double y, double w, double h) {
  cairo_save(cr);
  cairo_rectangle(cr, x, y, w, h);
  cairo_clip(cr);
  cairo_translate(cr, x, y);
  cairo_scale(cr, w / cairo_image_surface_get_width(img), h / cairo_image_surface_get_height(img));
  cairo_set_source_surface(cr, img, 0, 0);
  cairo_pattern_set_filter(cairo_get_source(cr), CAIRO_FILTER_NEAREST);
  cairo_paint(cr);
  cairo_restore(cr);
}

void draw_panel(cairo_t* cr, const Heatmap& m, const HeatmapFigure& f, double x0, double y0, double w, double h,
                double s) {
  const double pad = 8 * s, tick_font = 12 * s, label_font = 13.5 * s, title_font = 14.5 * s;
  const double bar_w = 14 * s, bar_gap = 10 * s;
  // The plot box: room for y ticks and label on the left, x ticks and label below, the title above, the bar right.
  const double left = x0 + 62 * s, top = y0 + 30 * s, right = x0 + w - (bar_w + bar_gap + 48 * s);
  const double bottom = y0 + h - 48 * s;
  const double bw = right - left, bh = bottom - top;
  const double lo = m.values.minCoeff(), hi = m.values.maxCoeff();

  cairo_surface_t* img = cells_image(m.values, lo, hi);
  paint_image(cr, img, left, top, bw, bh);
  cairo_surface_destroy(img);
  cairo_set_source_rgb(cr, 0.3, 0.3, 0.3);
  cairo_set_line_width(cr, 1 * s);
  cairo_rectangle(cr, left, top, bw, bh);
  cairo_stroke(cr);

  set_font(cr, tick_font);
  const Ticks xt = nice_ticks(m.x_lo, m.x_hi, 6), yt = nice_ticks(m.y_lo, m.y_hi, 6);
  for (double v : xt.values) {
    if (v < m.x_lo - 1e-9 || v > m.x_hi + 1e-9) continue;
    const double px = left + (v - m.x_lo) / (m.x_hi - m.x_lo) * bw;
    cairo_move_to(cr, px, bottom);
    cairo_line_to(cr, px, bottom + 4 * s);
    cairo_stroke(cr);
    show_text(cr, tick_label(v, xt.step, TickStyle::Plain), px, bottom + 4 * s + tick_font, 0.5);
  }
  for (double v : yt.values) {
    if (v < m.y_lo - 1e-9 || v > m.y_hi + 1e-9) continue;
    const double py = bottom - (v - m.y_lo) / (m.y_hi - m.y_lo) * bh;
    cairo_move_to(cr, left - 4 * s, py);
    cairo_line_to(cr, left, py);
    cairo_stroke(cr);
    show_text(cr, tick_label(v, yt.step, TickStyle::Plain), left - 6 * s, py + tick_font * 0.35, 1);
  }
  cairo_set_source_rgb(cr, 0.13, 0.13, 0.13);
  set_font(cr, label_font);
  show_text(cr, f.x_label, left + bw / 2, bottom + 4 * s + tick_font + pad + label_font, 0.5);
  cairo_save(cr);
  cairo_translate(cr, x0 + label_font + 2 * s, top + bh / 2);  // show_text places text at the origin, so move it
  cairo_rotate(cr, -std::numbers::pi / 2);
  show_text(cr, f.y_label, 0, 0, 0.5);
  cairo_restore(cr);
  set_font(cr, title_font, true);
  show_text(cr, m.title, left + bw / 2, top - pad, 0.5);

  // The colour bar: the panel's own range, bottom to top.
  const double bx = right + bar_gap;
  Eigen::MatrixXd ramp(1, 256);
  for (int j = 0; j < 256; ++j) ramp(0, j) = j / 255.0;
  cairo_surface_t* bar = cells_image(ramp, 0, 1);
  paint_image(cr, bar, bx, top, bar_w, bh);
  cairo_surface_destroy(bar);
  cairo_set_source_rgb(cr, 0.3, 0.3, 0.3);
  cairo_rectangle(cr, bx, top, bar_w, bh);
  cairo_stroke(cr);
  set_font(cr, tick_font);
  const Ticks bt = nice_ticks(lo, hi, 5);
  for (double v : bt.values) {
    if (v < lo - 1e-12 * std::max(1.0, std::abs(lo)) || v > hi + 1e-12 * std::max(1.0, std::abs(hi)) || !(hi > lo))
      continue;
    const double py = bottom - (v - lo) / (hi - lo) * bh;
    cairo_move_to(cr, bx + bar_w, py);
    cairo_line_to(cr, bx + bar_w + 3 * s, py);
    cairo_stroke(cr);
    show_text(cr, tick_label(v, bt.step, TickStyle::Plain), bx + bar_w + 5 * s, py + tick_font * 0.35, 0);
  }
  if (!m.bar_label.empty()) show_text(cr, m.bar_label, bx + bar_w / 2, bottom + 4 * s + tick_font, 0.5);
}

}  // namespace

void viridis(double t, double& r, double& g, double& b) {
  const double x = std::clamp(std::isfinite(t) ? t : 0.0, 0.0, 1.0) * (kViridis.size() - 1);
  const std::size_t k = std::min(static_cast<std::size_t>(x), kViridis.size() - 2);
  const double u = x - static_cast<double>(k);
  r = kViridis[k][0] + u * (kViridis[k + 1][0] - kViridis[k][0]);
  g = kViridis[k][1] + u * (kViridis[k + 1][1] - kViridis[k][1]);
  b = kViridis[k][2] + u * (kViridis[k + 1][2] - kViridis[k][2]);
}

void draw_heatmaps(cairo_t* cr, double width, double height, const HeatmapFigure& f) {
  if (f.maps.empty()) throw Error("draw_heatmaps: no maps to draw");
  for (const Heatmap& m : f.maps)
    if (m.values.size() == 0 || !m.values.allFinite() || !(m.x_hi > m.x_lo) || !(m.y_hi > m.y_lo))
      throw Error(fmt::format("draw_heatmaps: map '{}' is empty, not finite, or has an empty axis range", m.title));
  const double s = std::clamp(std::min(width / (500.0 * static_cast<double>(f.maps.size())), height / 420), 0.6, 4.0);
  cairo_set_source_rgb(cr, 1, 1, 1);
  cairo_paint(cr);
  double top = 0;
  if (!f.title.empty()) {
    cairo_set_source_rgb(cr, 0.13, 0.13, 0.13);
    set_font(cr, 16 * s, true);
    show_text(cr, f.title, width / 2, 22 * s, 0.5);
    top = 30 * s;
  }
  const double pw = width / static_cast<double>(f.maps.size());
  for (std::size_t i = 0; i < f.maps.size(); ++i)
    draw_panel(cr, f.maps[i], f, pw * static_cast<double>(i), top, pw, height - top, s);
}

}  // namespace koop::draw
