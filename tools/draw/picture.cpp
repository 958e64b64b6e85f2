#include "tools/draw/picture.hpp"

#include <cairo-svg.h>

#include <algorithm>
#include <cctype>
#include <cstdio>

#include "koop/core/error.hpp"
#include "koop/core/atomic_file.hpp"
#include "tools/draw/cairo_handles.hpp"

namespace koop::draw {

namespace {

/// cairo's stream callback: appends to the FILE* in `closure`.
cairo_status_t write_to_file(void* closure, const unsigned char* data, unsigned int length) {
  return std::fwrite(data, 1, length, static_cast<std::FILE*>(closure)) == length ? CAIRO_STATUS_SUCCESS
                                                                                  : CAIRO_STATUS_WRITE_ERROR;
}

void check(cairo_status_t status, const std::string& path) {
  if (status != CAIRO_STATUS_SUCCESS)
    throw Error("cannot write " + path + ": " + cairo_status_to_string(status));
}

std::string lower_extension(const std::string& path) {
  const std::size_t dot = path.find_last_of('.'), slash = path.find_last_of('/');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return "";
  std::string ext = path.substr(dot);
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return ext;
}

}  // namespace

ImageCanvas::ImageCanvas(int width, int height)
    : surface(cairo_image_surface_create(CAIRO_FORMAT_ARGB32, width, height)), context(cairo_create(surface.get())) {
  if (cairo_status(context.get()) != CAIRO_STATUS_SUCCESS)
    throw Error(std::string("cannot make a ") + std::to_string(width) + "x" + std::to_string(height) +
                " image: " + cairo_status_to_string(cairo_status(context.get())));
}

PictureSize parse_size(const std::string& text) {
  PictureSize size;
  char x = 0, rest = 0;
  if (std::sscanf(text.c_str(), "%d%c%d%c", &size.width, &x, &size.height, &rest) != 3 || x != 'x' ||
      size.width < 16 || size.height < 16 || size.width > 8192 || size.height > 8192)
    throw Error("size '" + text + "' must be WIDTHxHEIGHT in pixels, 16 to 8192 each (e.g. 800x500)");
  return size;
}

PictureFormat picture_format(const std::string& path) {
  const std::string ext = lower_extension(path);
  if (ext == ".png") return PictureFormat::Png;
  if (ext == ".svg") return PictureFormat::Svg;
  throw Error("output " + path + " must end in .png or .svg");
}

void write_png(const std::string& path, cairo_surface_t* image) {
  AtomicFile out(path);
  check(cairo_surface_write_to_png_stream(image, write_to_file, out.stream()), path);
  out.commit();
}

void write_picture(const std::string& path, int width, int height, const std::function<void(cairo_t*)>& paint) {
  const PictureFormat format = picture_format(path);
  if (format == PictureFormat::Png) {
    ImageCanvas canvas(width, height);
    paint(canvas.cr());
    check(cairo_status(canvas.cr()), path);
    write_png(path, canvas.surface.get());
    return;
  }
  AtomicFile out(path);
  {
    SurfaceHandle svg(cairo_svg_surface_create_for_stream(write_to_file, out.stream(), width, height));
    ContextHandle cr(cairo_create(svg.get()));
    paint(cr.get());
    check(cairo_status(cr.get()), path);
    cr.reset();
    cairo_surface_finish(svg.get());  // flushes the document into the stream
    check(cairo_surface_status(svg.get()), path);
  }
  out.commit();
}

}  // namespace koop::draw
