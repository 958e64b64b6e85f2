#include "tools/draw/figure.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>

namespace koop::draw {

namespace {

constexpr const char* kFont = "DejaVu Sans";
constexpr Rgb kText{0.13, 0.13, 0.13}, kTickText{0.3, 0.3, 0.3}, kFrame{0.72, 0.72, 0.72}, kGrid{0.91, 0.91, 0.91};
constexpr double kBandAlpha = 0.2;

/// A rectangle in picture coordinates (y down).
struct Box {
  double x = 0, y = 0, w = 0, h = 0;
  bool contains(double px, double py) const { return px >= x && px <= x + w && py >= y && py <= y + h; }
};

/// Smallest and largest finite values seen.
struct Range {
  double lo = std::numeric_limits<double>::infinity(), hi = -std::numeric_limits<double>::infinity();
  void add(double v) {
    if (!std::isfinite(v)) return;
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  bool empty() const { return lo > hi; }
};

/// Text sizes and spacings for one picture size: 1 at 800 x 500.
struct Style {
  explicit Style(double width, double height)
      : scale(std::clamp(std::min(width / 800, height / 500), 0.6, 4.0)) {}
  double scale;
  double tick_font() const { return 12.5 * scale; }
  double label_font() const { return 14 * scale; }
  double title_font() const { return 16 * scale; }
  double legend_font() const { return 13 * scale; }
  double pad() const { return 8 * scale; }
  double line_width() const { return 2 * scale; }
};

void set_colour(cairo_t* cr, Rgb c, double alpha = 1) { cairo_set_source_rgba(cr, c.r, c.g, c.b, alpha); }

void set_font(cairo_t* cr, double size, bool bold = false) {
  cairo_select_font_face(cr, kFont, CAIRO_FONT_SLANT_NORMAL, bold ? CAIRO_FONT_WEIGHT_BOLD : CAIRO_FONT_WEIGHT_NORMAL);
  cairo_set_font_size(cr, size);
}

double text_width(cairo_t* cr, const std::string& s) {
  cairo_text_extents_t e;
  cairo_text_extents(cr, s.c_str(), &e);
  return e.x_advance;
}

/// Height of capital letters in the current font: what centres a label on a tick.
double cap_height(cairo_t* cr) {
  cairo_text_extents_t e;
  cairo_text_extents(cr, "0", &e);
  return -e.y_bearing;
}

/// Draws `s` with its baseline at y, its left edge, centre or right edge (align 0, 0.5, 1) at x.
void show_text(cairo_t* cr, const std::string& s, double x, double y, double align) {
  cairo_move_to(cr, x - align * text_width(cr, s), y);
  cairo_show_text(cr, s.c_str());
}

/// Maps data coordinates onto the plot box.
struct Mapping {
  Box box;
  Ticks xt, yt;
  double px(double x) const { return box.x + (x - xt.lo) / (xt.hi - xt.lo) * box.w; }
  double py(double y) const { return box.y + box.h - (y - yt.lo) / (yt.hi - yt.lo) * box.h; }
};

void add_path(cairo_t* cr, const Mapping& m, const std::vector<double>& xs, const std::vector<double>& ys) {
  bool pen_down = false;
  for (std::size_t i = 0; i < xs.size() && i < ys.size(); ++i) {
    if (!std::isfinite(xs[i]) || !std::isfinite(ys[i])) {
      pen_down = false;  // a gap in the data is a gap in the line
      continue;
    }
    if (pen_down) cairo_line_to(cr, m.px(xs[i]), m.py(ys[i]));
    else cairo_move_to(cr, m.px(xs[i]), m.py(ys[i]));
    pen_down = true;
  }
}

void draw_band(cairo_t* cr, const Mapping& m, const Series& s) {
  const std::size_t n = std::min({s.x.size(), s.low.size(), s.high.size()});
  if (n < 2) return;
  cairo_move_to(cr, m.px(s.x[0]), m.py(s.high[0]));
  for (std::size_t i = 1; i < n; ++i) cairo_line_to(cr, m.px(s.x[i]), m.py(s.high[i]));
  for (std::size_t i = n; i-- > 0;) cairo_line_to(cr, m.px(s.x[i]), m.py(s.low[i]));
  cairo_close_path(cr);
  set_colour(cr, s.colour, kBandAlpha);
  cairo_fill(cr);
}

void draw_grid_and_ticks(cairo_t* cr, const Mapping& m, const Figure& f, const Style& st) {
  const Box& b = m.box;
  cairo_set_line_width(cr, 1);
  set_colour(cr, kGrid);
  for (double v : m.xt.values) {
    const double x = std::round(m.px(v)) + 0.5;  // whole pixels keep one-pixel lines sharp
    cairo_move_to(cr, x, b.y);
    cairo_line_to(cr, x, b.y + b.h);
  }
  for (double v : m.yt.values) {
    const double y = std::round(m.py(v)) + 0.5;
    cairo_move_to(cr, b.x, y);
    cairo_line_to(cr, b.x + b.w, y);
  }
  cairo_stroke(cr);

  set_font(cr, st.tick_font());
  set_colour(cr, kTickText);
  const double cap = cap_height(cr);
  for (double v : m.xt.values)
    show_text(cr, tick_label(v, m.xt.step, f.x_style), m.px(v), b.y + b.h + st.pad() + cap, 0.5);
  for (double v : m.yt.values)
    show_text(cr, tick_label(v, m.yt.step, f.y_style), b.x - st.pad(), m.py(v) + cap / 2, 1);
}

void draw_axis_labels(cairo_t* cr, const Box& plot, const Figure& f, const Style& st, double width, double height) {
  set_font(cr, st.label_font());
  set_colour(cr, kText);
  cairo_font_extents_t fe;
  cairo_font_extents(cr, &fe);
  show_text(cr, f.x_label, plot.x + plot.w / 2, height - st.pad() - fe.descent, 0.5);
  cairo_save(cr);
  cairo_translate(cr, st.pad() + fe.ascent, plot.y + plot.h / 2);
  cairo_rotate(cr, -std::numbers::pi / 2);
  show_text(cr, f.y_label, 0, 0, 0.5);
  cairo_restore(cr);
  if (!f.title.empty()) {
    set_font(cr, st.title_font(), true);
    cairo_font_extents(cr, &fe);
    show_text(cr, f.title, width / 2, st.pad() * 1.5 + fe.ascent, 0.5);
  }
}

/// How many drawn points of the figure fall inside `box`: the legend goes where this is smallest.
std::size_t points_inside(const Mapping& m, const Figure& f, const Box& box) {
  std::size_t n = 0;
  for (const Series& s : f.series)
    for (std::size_t i = 0; i < s.x.size(); ++i) {
      for (const std::vector<double>* ys : {&s.y, &s.low, &s.high})
        if (i < ys->size() && box.contains(m.px(s.x[i]), m.py((*ys)[i]))) ++n;
    }
  return n;
}

void draw_legend(cairo_t* cr, const Mapping& m, const Figure& f, const Style& st) {
  if (f.series.empty()) return;
  set_font(cr, st.legend_font());
  cairo_font_extents_t fe;
  cairo_font_extents(cr, &fe);
  const double swatch = 26 * st.scale, row = fe.height * 1.25, pad = st.pad();
  double label_w = 0;
  for (const Series& s : f.series) label_w = std::max(label_w, text_width(cr, s.label));
  const double w = pad + swatch + pad + label_w + pad, h = pad + row * static_cast<double>(f.series.size()) + pad / 2;
  const Box& b = m.box;
  const double inset = pad * 1.5;
  // Lower right first (rising curves leave it empty), then the other corners.
  const std::array<Box, 4> corners{Box{b.x + b.w - inset - w, b.y + b.h - inset - h, w, h},
                                   Box{b.x + inset, b.y + inset, w, h},
                                   Box{b.x + b.w - inset - w, b.y + inset, w, h},
                                   Box{b.x + inset, b.y + b.h - inset - h, w, h}};
  Box where = corners[0];
  std::size_t fewest = std::numeric_limits<std::size_t>::max();
  for (const Box& c : corners) {
    const std::size_t n = points_inside(m, f, c);
    if (n < fewest) fewest = n, where = c;
  }
  cairo_rectangle(cr, where.x, where.y, where.w, where.h);
  cairo_set_source_rgba(cr, 1, 1, 1, 0.9);
  cairo_fill_preserve(cr);
  set_colour(cr, kFrame);
  cairo_set_line_width(cr, 1);
  cairo_stroke(cr);
  for (std::size_t i = 0; i < f.series.size(); ++i) {
    const Series& s = f.series[i];
    const double mid = where.y + pad + row * (static_cast<double>(i) + 0.5), x0 = where.x + pad;
    if (!s.low.empty()) {
      cairo_rectangle(cr, x0, mid - row * 0.3, swatch, row * 0.6);
      set_colour(cr, s.colour, kBandAlpha);
      cairo_fill(cr);
    }
    cairo_move_to(cr, x0, mid);
    cairo_line_to(cr, x0 + swatch, mid);
    set_colour(cr, s.colour);
    cairo_set_line_width(cr, st.line_width() * 1.2);
    cairo_stroke(cr);
    set_colour(cr, kText);
    show_text(cr, s.label, x0 + swatch + pad, mid + (fe.ascent - fe.descent) / 2, 0);
  }
}

}  // namespace

Rgb palette_colour(std::size_t i) {
  static constexpr std::array<Rgb, 8> kPalette{{{0.000, 0.447, 0.698},    // blue
                                                {0.835, 0.369, 0.000},    // vermillion
                                                {0.000, 0.620, 0.451},    // bluish green
                                                {0.800, 0.475, 0.655},    // reddish purple
                                                {0.902, 0.624, 0.000},    // orange
                                                {0.337, 0.706, 0.914},    // sky blue
                                                {0.25, 0.25, 0.25},       // grey
                                                {0.941, 0.894, 0.259}}};  // yellow
  return kPalette[i % kPalette.size()];
}

void draw_figure(cairo_t* cr, double width, double height, const Figure& f) {
  const Style st(width, height);
  cairo_save(cr);
  cairo_set_source_rgb(cr, 1, 1, 1);
  cairo_paint(cr);

  Range xr, yr;
  for (const Series& s : f.series) {
    for (double v : s.x) xr.add(v);
    for (const std::vector<double>* ys : {&s.y, &s.low, &s.high})
      for (double v : *ys) yr.add(v);
  }
  if (xr.empty()) xr.lo = 0, xr.hi = 1;
  if (yr.empty()) yr.lo = 0, yr.hi = 1;
  Mapping m;
  m.xt = nice_ticks(xr.lo, xr.hi, 8);
  m.yt = nice_ticks(yr.lo, yr.hi, 8);

  // Margins from the text they hold.
  set_font(cr, st.tick_font());
  double y_tick_w = 0;
  for (double v : m.yt.values) y_tick_w = std::max(y_tick_w, text_width(cr, tick_label(v, m.yt.step, f.y_style)));
  const double last_x_tick_w = text_width(cr, tick_label(m.xt.values.back(), m.xt.step, f.x_style));
  const double tick_h = cap_height(cr);
  set_font(cr, st.label_font());
  cairo_font_extents_t label;
  cairo_font_extents(cr, &label);
  set_font(cr, st.title_font(), true);
  cairo_font_extents_t title;
  cairo_font_extents(cr, &title);
  const double pad = st.pad();
  const double left = pad + label.height + pad + y_tick_w + pad;
  const double bottom = pad + tick_h + pad + label.height + pad;
  const double top = f.title.empty() ? pad * 2 : pad * 3 + title.height;
  const double right = std::max(pad * 3, last_x_tick_w / 2 + pad);
  m.box = {left, top, std::max(10.0, width - left - right), std::max(10.0, height - top - bottom)};

  draw_grid_and_ticks(cr, m, f, st);
  cairo_save(cr);
  cairo_rectangle(cr, m.box.x, m.box.y, m.box.w, m.box.h);
  cairo_clip(cr);
  for (const Series& s : f.series) draw_band(cr, m, s);
  cairo_set_line_join(cr, CAIRO_LINE_JOIN_ROUND);
  cairo_set_line_cap(cr, CAIRO_LINE_CAP_ROUND);
  cairo_set_line_width(cr, st.line_width());
  for (const Series& s : f.series) {
    add_path(cr, m, s.x, s.y);
    set_colour(cr, s.colour);
    cairo_stroke(cr);
  }
  cairo_restore(cr);
  cairo_rectangle(cr, std::round(m.box.x) + 0.5, std::round(m.box.y) + 0.5, std::round(m.box.w),
                  std::round(m.box.h));
  set_colour(cr, kFrame);
  cairo_set_line_width(cr, 1);
  cairo_stroke(cr);
  draw_axis_labels(cr, m.box, f, st, width, height);
  draw_legend(cr, m, f, st);
  cairo_restore(cr);
}

}  // namespace koop::draw
