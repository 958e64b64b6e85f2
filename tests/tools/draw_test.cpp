// koop_draw's arithmetic: 1-2-5 ticks and their labels, CSV metrics, moving averages, seeds combined into a band,
// and the scene painter's camera mapping (world y up, aspect kept).

#include <doctest/doctest.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>

#include "koop/core/error.hpp"
#include "tools/draw/cairo_handles.hpp"
#include "tools/draw/curves.hpp"
#include "tools/draw/scene_painter.hpp"
#include "tools/draw/ticks.hpp"

using namespace koop::draw;

namespace {

std::string write_temp(const std::string& name, const std::string& text) {
  const std::string path = (std::filesystem::temp_directory_path() / name).string();
  std::ofstream(path, std::ios::binary) << text;
  return path;
}

/// The red, green and blue bytes of pixel (x, y) of an ARGB32 image.
std::array<int, 3> pixel(cairo_surface_t* s, int x, int y) {
  cairo_surface_flush(s);
  const unsigned char* row = cairo_image_surface_get_data(s) + y * cairo_image_surface_get_stride(s);
  const auto word = reinterpret_cast<const std::uint32_t*>(row)[x];
  return {static_cast<int>((word >> 16) & 255), static_cast<int>((word >> 8) & 255), static_cast<int>(word & 255)};
}

}  // namespace

TEST_CASE("ticks fall on 1-2-5 steps and cover the data") {
  Ticks t = nice_ticks(8192, 2998272);
  CHECK(t.step == 500000);
  CHECK(t.lo == 0);
  CHECK(t.hi == 3000000);
  CHECK(t.values.size() == 7);
  t = nice_ticks(-127.7, 194.1);
  CHECK(t.step == 50);
  CHECK(t.lo == -150);
  CHECK(t.hi == 200);
  t = nice_ticks(-980, 250);
  CHECK(t.step == 200);
  CHECK(t.values.size() <= 9);
  t = nice_ticks(0.013, 0.087);
  CHECK(t.step == doctest::Approx(0.01));
  t = nice_ticks(5, 5);  // one value: a small range around it
  CHECK(t.lo < 5);
  CHECK(t.hi > 5);
  for (double v : nice_ticks(-0.3, 0.7).values)
    if (v == 0) CHECK(!std::signbit(v));  // no "-0" from rounding
}

TEST_CASE("tick labels use as few decimals as the step needs, and k/M for counts") {
  CHECK(tick_label(0, 0.5, TickStyle::Plain) == "0");
  CHECK(tick_label(1.5, 0.5, TickStyle::Plain) == "1.5");
  CHECK(tick_label(-150, 50, TickStyle::Plain) == "\u2212" "150");
  CHECK(tick_label(500000, 500000, TickStyle::Si) == "500k");
  CHECK(tick_label(1000000, 500000, TickStyle::Si) == "1M");
  CHECK(tick_label(1500000, 500000, TickStyle::Si) == "1.5M");
  CHECK(tick_label(4000, 1000, TickStyle::Si) == "4k");
  CHECK(tick_label(250, 50, TickStyle::Si) == "250");
}

TEST_CASE("a log10 axis has its ticks at whole decades, labelled with the values themselves") {
  const Ticks t = decade_ticks(std::log10(0.0026), std::log10(41.2));  // 0.0026 ms to 41 ms
  CHECK(t.step == 1);
  CHECK(t.lo == -3);
  CHECK(t.hi == 2);
  CHECK(t.values.size() == 6);
  CHECK(tick_label(-2, 1, TickStyle::Log10) == "0.01");
  CHECK(tick_label(0, 1, TickStyle::Log10) == "1");
  CHECK(tick_label(2, 1, TickStyle::Log10) == "100");
  const Ticks wide = decade_ticks(-12, 12);  // many decades: every second one or more, still whole
  CHECK(wide.values.size() <= 9);
  for (double v : wide.values) CHECK(v == std::round(v));
}

TEST_CASE("read_csv reads numbers, empty cells as NaN, and leaves out an unfinished last row") {
  const std::string path = write_temp("koop_draw_test.csv", "a,b\n1,2\n3,\n5,6");
  const Table t = read_csv(path);
  REQUIRE(t.column("b"));
  CHECK(t.column("a")->size() == 2);
  CHECK(t.column("b")->at(0) == 2);
  CHECK(std::isnan(t.column("b")->at(1)));
  CHECK(t.column("c") == nullptr);
  CHECK_THROWS_AS(read_csv(write_temp("koop_draw_bad.csv", "a,b\n1,x\n")), koop::Error);
  CHECK_THROWS_AS(read_csv(write_temp("koop_draw_ragged.csv", "a,b\n1\n")), koop::Error);
  CHECK_THROWS_AS(read_csv(write_temp("koop_draw_empty.csv", "")), koop::Error);
  CHECK_THROWS_AS(read_csv("/nonexistent/metrics.csv"), koop::Error);
}

TEST_CASE("curves keep finite points in x order; the moving average trails over the window") {
  const Curve c = finite_points({3, 1, 2, NAN, 4}, {30, 10, 20, 99, NAN});
  CHECK(c.x == std::vector<double>{1, 2, 3});
  CHECK(c.y == std::vector<double>{10, 20, 30});
  const Curve m = moving_average(c, 2);
  CHECK(m.y == std::vector<double>{10, 15, 25});
  CHECK(moving_average(c, 1).y == c.y);
}

TEST_CASE("combine averages seeds on the range they share, with a min-max or std band") {
  const Curve a{{0, 1, 2, 3}, {0, 2, 4, 6}}, b{{0, 2}, {2, 2}};
  const BandCurve mm = combine({a, b}, Spread::MinMax);
  CHECK(mm.x == std::vector<double>{0, 1, 2});  // b ends at 2
  CHECK(mm.mean == std::vector<double>{1, 2, 3});
  CHECK(mm.low == std::vector<double>{0, 2, 2});
  CHECK(mm.high == std::vector<double>{2, 2, 4});
  const BandCurve sd = combine({a, b}, Spread::Std);
  CHECK(sd.low[0] == doctest::Approx(0));
  CHECK(sd.high[2] == doctest::Approx(4));
  CHECK(combine({Curve{{0, 1}, {0, 0}}, Curve{{2, 3}, {0, 0}}}, Spread::MinMax).x.empty());  // no overlap
}

TEST_CASE("paint_scene maps the camera box onto the image with y up and the aspect kept") {
  ImageCanvas canvas(200, 100);
  koop::envs::Scene scene;
  scene.camera = {-1, 1, -1, 1};  // square: widened to x in [-2, 2] on a 2:1 image
  scene.background = {1, 1, 1, 1};
  scene.shapes.push_back(koop::envs::Polygon{{{0, 0}, {1, 0}, {1, 1}, {0, 1}}, {1, 0, 0, 1}});
  paint_scene(canvas.cr(), 200, 100, scene);
  CHECK(pixel(canvas.surface.get(), 125, 25) == std::array<int, 3>{255, 0, 0});      // upper right of the centre
  CHECK(pixel(canvas.surface.get(), 125, 75) == std::array<int, 3>{255, 255, 255});  // below it: background
  CHECK(pixel(canvas.surface.get(), 160, 25) == std::array<int, 3>{255, 255, 255});  // x = 1.2, outside
}
