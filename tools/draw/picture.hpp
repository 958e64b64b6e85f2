#pragma once
// Pictures to PNG or SVG files, chosen by the file's extension, written atomically.

#include <cairo.h>

#include <functional>
#include <string>

namespace koop::draw {

/// A picture's size in pixels.
struct PictureSize {
  int width = 0, height = 0;
};

/// Reads "WIDTHxHEIGHT" (e.g. 800x500), each side 16 to 8192 pixels; throws koop::Error otherwise.
PictureSize parse_size(const std::string& text);

/// The picture formats a file name can ask for.
enum class PictureFormat { Png, Svg };

/// The format `path` names by its extension (.png or .svg, any case); throws koop::Error for anything else.
PictureFormat picture_format(const std::string& path);

/// Draws a width x height picture with `paint` and writes it to `path` (PNG or SVG by extension) through a
/// temporary file; throws koop::Error on a bad extension, an unwritable path or a cairo failure.
void write_picture(const std::string& path, int width, int height, const std::function<void(cairo_t*)>& paint);

/// Writes an image surface as a PNG file through a temporary file; throws koop::Error on failure.
void write_png(const std::string& path, cairo_surface_t* image);

}  // namespace koop::draw
