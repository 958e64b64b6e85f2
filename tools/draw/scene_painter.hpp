#pragma once
// An env's Scene painted with cairo: the camera box mapped onto the picture (world y up), shapes in list order,
// and a text panel for what a rollout frame reports (step, return, action).

#include <cairo.h>

#include <string>
#include <vector>

#include "koop/envs/scene.hpp"

namespace koop::draw {

/// Paints `scene` over a width x height area. The camera box is widened (or heightened) about its centre to the
/// area's aspect ratio, so the picture is never stretched and the camera's whole box stays in view.
void paint_scene(cairo_t* cr, double width, double height, const envs::Scene& scene);

/// Lines of monospaced text in a translucent panel at the top-left corner; font size in pixels.
void paint_text_panel(cairo_t* cr, const std::vector<std::string>& lines, double font_size);

}  // namespace koop::draw
