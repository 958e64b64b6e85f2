#include "tools/draw/scene_painter.hpp"

#include <algorithm>
#include <numbers>
#include <variant>

namespace koop::draw {

namespace {

bool visible(const envs::Colour& c) { return c.a > 0; }

void set_colour(cairo_t* cr, const envs::Colour& c) { cairo_set_source_rgba(cr, c.r, c.g, c.b, c.a); }

/// Fills and/or outlines the current path; outlines are one pixel wide whatever the world scale.
void fill_and_stroke(cairo_t* cr, const envs::Colour& fill, const envs::Colour& stroke, double pixel) {
  if (visible(fill)) {
    set_colour(cr, fill);
    if (visible(stroke)) cairo_fill_preserve(cr);
    else cairo_fill(cr);
  }
  if (visible(stroke)) {
    set_colour(cr, stroke);
    cairo_set_line_width(cr, pixel);
    cairo_stroke(cr);
  }
  cairo_new_path(cr);
}

void paint_shape(cairo_t* cr, const envs::Polygon& p, double pixel) {
  if (p.points.size() < 2) return;
  cairo_move_to(cr, p.points[0].x, p.points[0].y);
  for (std::size_t i = 1; i < p.points.size(); ++i) cairo_line_to(cr, p.points[i].x, p.points[i].y);
  cairo_close_path(cr);
  fill_and_stroke(cr, p.fill, p.stroke, pixel);
}

void paint_shape(cairo_t* cr, const envs::Circle& c, double pixel) {
  cairo_new_sub_path(cr);
  cairo_arc(cr, c.centre.x, c.centre.y, c.radius, 0, 2 * std::numbers::pi);
  fill_and_stroke(cr, c.fill, c.stroke, pixel);
}

void paint_shape(cairo_t* cr, const envs::Line& l, double pixel) {
  if (l.points.size() < 2 || !visible(l.colour)) return;
  cairo_move_to(cr, l.points[0].x, l.points[0].y);
  for (std::size_t i = 1; i < l.points.size(); ++i) cairo_line_to(cr, l.points[i].x, l.points[i].y);
  set_colour(cr, l.colour);
  cairo_set_line_width(cr, std::max(l.width, pixel * 0.75));  // thinner than a pixel would flicker in a video
  cairo_stroke(cr);
}

}  // namespace

void paint_scene(cairo_t* cr, double width, double height, const envs::Scene& scene) {
  cairo_save(cr);
  cairo_rectangle(cr, 0, 0, width, height);
  cairo_clip(cr);
  set_colour(cr, {scene.background.r, scene.background.g, scene.background.b, 1});
  cairo_paint(cr);

  const envs::Camera& cam = scene.camera;
  const double cam_w = std::max(cam.x_max - cam.x_min, 1e-9), cam_h = std::max(cam.y_max - cam.y_min, 1e-9);
  const double scale = std::min(width / cam_w, height / cam_h);  // pixels per world unit
  const double cx = (cam.x_min + cam.x_max) / 2, cy = (cam.y_min + cam.y_max) / 2;
  cairo_translate(cr, width / 2, height / 2);
  cairo_scale(cr, scale, -scale);  // world y up
  cairo_translate(cr, -cx, -cy);
  cairo_set_line_join(cr, CAIRO_LINE_JOIN_ROUND);
  cairo_set_line_cap(cr, CAIRO_LINE_CAP_ROUND);
  const double pixel = 1 / scale;
  for (const envs::Shape& shape : scene.shapes)
    std::visit([&](const auto& s) { paint_shape(cr, s, pixel); }, shape);
  cairo_restore(cr);
}

void paint_text_panel(cairo_t* cr, const std::vector<std::string>& lines, double font_size) {
  if (lines.empty()) return;
  cairo_save(cr);
  cairo_select_font_face(cr, "DejaVu Sans Mono", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
  cairo_set_font_size(cr, font_size);
  cairo_font_extents_t fe;
  cairo_font_extents(cr, &fe);
  double w = 0;
  for (const std::string& line : lines) {
    cairo_text_extents_t e;
    cairo_text_extents(cr, line.c_str(), &e);
    w = std::max(w, e.x_advance);
  }
  const double pad = font_size * 0.5, margin = font_size * 0.5;
  const double h = fe.height * static_cast<double>(lines.size());
  cairo_rectangle(cr, margin, margin, w + 2 * pad, h + 2 * pad);
  cairo_set_source_rgba(cr, 1, 1, 1, 0.75);
  cairo_fill(cr);
  cairo_set_source_rgb(cr, 0.1, 0.1, 0.1);
  for (std::size_t i = 0; i < lines.size(); ++i) {
    cairo_move_to(cr, margin + pad, margin + pad + fe.ascent + fe.height * static_cast<double>(i));
    cairo_show_text(cr, lines[i].c_str());
  }
  cairo_restore(cr);
}

}  // namespace koop::draw
