#pragma once
// Owning handles for cairo's reference-counted objects, so every early exit releases them.

#include <cairo.h>

#include <memory>

namespace koop::draw {

struct SurfaceRelease {
  void operator()(cairo_surface_t* s) const { cairo_surface_destroy(s); }
};
struct ContextRelease {
  void operator()(cairo_t* c) const { cairo_destroy(c); }
};

/// An owned cairo surface.
using SurfaceHandle = std::unique_ptr<cairo_surface_t, SurfaceRelease>;
/// An owned cairo drawing context.
using ContextHandle = std::unique_ptr<cairo_t, ContextRelease>;

/// A width x height ARGB32 image surface and a context drawing on it; throws koop::Error if cairo cannot make it.
struct ImageCanvas {
  ImageCanvas(int width, int height);
  SurfaceHandle surface;
  ContextHandle context;
  cairo_t* cr() const { return context.get(); }
};

}  // namespace koop::draw
