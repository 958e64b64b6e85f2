#pragma once
// Text on a cairo surface, shared by the charts and the heat maps: one font, and labels aligned on a point.

#include <cairo.h>

#include <string>

namespace koop::draw {

/// The font of every label (Debian's fonts-dejavu-core).
inline constexpr const char* kFont = "DejaVu Sans";

/// Selects the label font at `size` points, bold or regular.
inline void set_font(cairo_t* cr, double size, bool bold = false) {
  cairo_select_font_face(cr, kFont, CAIRO_FONT_SLANT_NORMAL, bold ? CAIRO_FONT_WEIGHT_BOLD : CAIRO_FONT_WEIGHT_NORMAL);
  cairo_set_font_size(cr, size);
}

/// How far `s` advances the pen in the current font.
inline double text_width(cairo_t* cr, const std::string& s) {
  cairo_text_extents_t e;
  cairo_text_extents(cr, s.c_str(), &e);
  return e.x_advance;
}

/// Draws `s` with its baseline at y, its left edge, centre or right edge (align 0, 0.5, 1) at x.
inline void show_text(cairo_t* cr, const std::string& s, double x, double y, double align) {
  cairo_move_to(cr, x - align * text_width(cr, s), y);
  cairo_show_text(cr, s.c_str());
}

}  // namespace koop::draw
