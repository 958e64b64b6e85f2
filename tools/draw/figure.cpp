#include "tools/draw/figure.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>
#include <optional>

#include "tools/draw/text.hpp"

namespace koop::draw {

namespace {

constexpr Rgb kText{0.13, 0.13, 0.13}, kTickText{0.3, 0.3, 0.3}, kFrame{0.72, 0.72, 0.72}, kGrid{0.91, 0.91, 0.91};
constexpr double kBandAlpha = 0.2;

/// A rectangle in picture coordinates (y down).
struct Box {
  double x = 0, y = 0, w = 0, h = 0;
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

/// Height of capital letters in the current font: what centres a label on a tick.
double cap_height(cairo_t* cr) {
  cairo_text_extents_t e;
  cairo_text_extents(cr, "0", &e);
  return -e.y_bearing;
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

/// y of series values `ys` at x (linear between points; x within the series' range, xs sorted).
double value_at(const std::vector<double>& xs, const std::vector<double>& ys, double x) {
  const auto it = std::lower_bound(xs.begin(), xs.end(), x);
  const auto i = static_cast<std::size_t>(std::clamp<std::ptrdiff_t>(it - xs.begin(), 1, std::ssize(xs) - 1));
  const double t = xs[i] == xs[i - 1] ? 1 : (x - xs[i - 1]) / (xs[i] - xs[i - 1]);
  return ys[i - 1] + t * (ys[i] - ys[i - 1]);
}

/// How much of the drawn data (lines and bands, sampled across the plot) falls inside `box`.
std::size_t data_inside(const Mapping& m, const Figure& f, const Box& box) {
  constexpr int kSamples = 300;
  std::size_t n = 0;
  for (const Series& s : f.series) {
    if (s.x.size() < 2 || s.y.size() != s.x.size()) continue;
    const bool band = s.low.size() == s.x.size() && s.high.size() == s.x.size();
    for (int k = 0; k < kSamples; ++k) {
      const double x = m.xt.lo + (k + 0.5) / kSamples * (m.xt.hi - m.xt.lo);
      if (x < s.x.front() || x > s.x.back()) continue;
      const double px = m.px(x);
      if (px < box.x || px > box.x + box.w) continue;
      const double py = m.py(value_at(s.x, s.y, x));
      if (py >= box.y && py <= box.y + box.h) ++n;
      if (!band) continue;
      const double top = m.py(value_at(s.x, s.high, x)), bottom = m.py(value_at(s.x, s.low, x));
      if (std::min(top, bottom) <= box.y + box.h && std::max(top, bottom) >= box.y) ++n;
    }
  }
  return n;
}

/// Sizes shared by the legend's entries.
struct LegendMetrics {
  double swatch = 0, row = 0, pad = 0, ascent = 0, descent = 0;
  std::vector<double> label_widths;
};

LegendMetrics legend_metrics(cairo_t* cr, const Figure& f, const Style& st) {
  set_font(cr, st.legend_font());
  cairo_font_extents_t fe;
  cairo_font_extents(cr, &fe);
  LegendMetrics lm{26 * st.scale, fe.height * 1.25, st.pad(), fe.ascent, fe.descent, {}};
  for (const Series& s : f.series) lm.label_widths.push_back(text_width(cr, s.label));
  return lm;
}

/// One entry: a line swatch (over a tinted block when the series has a band) and its label, centred on `mid`.
void draw_legend_entry(cairo_t* cr, const Series& s, double x0, double mid, const LegendMetrics& lm,
                       const Style& st) {
  if (!s.low.empty()) {
    cairo_rectangle(cr, x0, mid - lm.row * 0.3, lm.swatch, lm.row * 0.6);
    set_colour(cr, s.colour, kBandAlpha);
    cairo_fill(cr);
  }
  cairo_move_to(cr, x0, mid);
  cairo_line_to(cr, x0 + lm.swatch, mid);
  set_colour(cr, s.colour);
  cairo_set_line_width(cr, st.line_width() * 1.2);
  cairo_stroke(cr);
  set_colour(cr, kText);
  show_text(cr, s.label, x0 + lm.swatch + lm.pad, mid + (lm.ascent - lm.descent) / 2, 0);
}

/// The legend as a framed column of entries inside the plot, in the corner where it hides no data, if any.
std::optional<Box> free_legend_corner(const Mapping& m, const Figure& f, const LegendMetrics& lm) {
  double label_w = 0;
  for (double w : lm.label_widths) label_w = std::max(label_w, w);
  const double w = lm.pad * 3 + lm.swatch + label_w, h = lm.pad * 1.5 + lm.row * static_cast<double>(f.series.size());
  const Box& b = m.box;
  const double inset = lm.pad * 1.5;
  // Lower right first (rising curves leave it empty), then the other corners.
  for (const Box& c : {Box{b.x + b.w - inset - w, b.y + b.h - inset - h, w, h}, Box{b.x + inset, b.y + inset, w, h},
                       Box{b.x + b.w - inset - w, b.y + inset, w, h}, Box{b.x + inset, b.y + b.h - inset - h, w, h}}) {
    const Box margin{c.x - lm.pad / 2, c.y - lm.pad / 2, c.w + lm.pad, c.h + lm.pad};  // keep clear of lines
    if (w < b.w && h < b.h && data_inside(m, f, margin) == 0) return c;
  }
  return std::nullopt;
}

void draw_legend_column(cairo_t* cr, const Box& where, const Figure& f, const LegendMetrics& lm, const Style& st) {
  set_font(cr, st.legend_font());
  cairo_rectangle(cr, where.x, where.y, where.w, where.h);
  cairo_set_source_rgba(cr, 1, 1, 1, 0.9);
  cairo_fill_preserve(cr);
  set_colour(cr, kFrame);
  cairo_set_line_width(cr, 1);
  cairo_stroke(cr);
  for (std::size_t i = 0; i < f.series.size(); ++i)
    draw_legend_entry(cr, f.series[i], where.x + lm.pad, where.y + lm.pad + lm.row * (static_cast<double>(i) + 0.5),
                      lm, st);
}

/// The entries of each row when the legend runs in rows `width` wide (for a legend above the plot).
std::vector<std::vector<std::size_t>> legend_rows(const LegendMetrics& lm, double width) {
  std::vector<std::vector<std::size_t>> rows(1);
  double used = 0;
  for (std::size_t i = 0; i < lm.label_widths.size(); ++i) {
    const double w = lm.swatch + lm.pad + lm.label_widths[i] + lm.pad * 3;
    if (used > 0 && used + w > width) {
      rows.emplace_back();
      used = 0;
    }
    rows.back().push_back(i);
    used += w;
  }
  return rows;
}

void draw_legend_rows(cairo_t* cr, const std::vector<std::vector<std::size_t>>& rows, double x, double y,
                      const Figure& f, const LegendMetrics& lm, const Style& st) {
  set_font(cr, st.legend_font());
  for (std::size_t r = 0; r < rows.size(); ++r) {
    double at = x;
    for (std::size_t i : rows[r]) {
      draw_legend_entry(cr, f.series[i], at, y + lm.row * (static_cast<double>(r) + 0.5), lm, st);
      at += lm.swatch + lm.pad + lm.label_widths[i] + lm.pad * 3;
    }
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
  m.xt = f.x_style == TickStyle::Log10 ? decade_ticks(xr.lo, xr.hi, 8) : nice_ticks(xr.lo, xr.hi, 8);
  m.yt = f.y_style == TickStyle::Log10 ? decade_ticks(yr.lo, yr.hi, 8) : nice_ticks(yr.lo, yr.hi, 8);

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

  // The legend goes inside the plot where it hides nothing; failing that, in rows above the plot.
  const LegendMetrics lm = legend_metrics(cr, f, st);
  std::optional<Box> corner;
  std::vector<std::vector<std::size_t>> rows;
  if (!f.series.empty()) {
    corner = free_legend_corner(m, f, lm);
    if (!corner) {
      rows = legend_rows(lm, m.box.w);
      const double legend_h = lm.row * static_cast<double>(rows.size()) + pad;
      m.box.y += legend_h;
      m.box.h = std::max(10.0, m.box.h - legend_h);
    }
  }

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
  if (corner) draw_legend_column(cr, *corner, f, lm, st);
  else if (!rows.empty()) draw_legend_rows(cr, rows, m.box.x, top, f, lm, st);
  cairo_restore(cr);
}

}  // namespace koop::draw
