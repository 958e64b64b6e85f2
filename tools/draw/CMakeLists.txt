# koop_draw: cairo drawing for koop plot and koop render (charts, env scenes, PNG/SVG files, ffmpeg videos).
find_package(PkgConfig REQUIRED)
pkg_check_modules(CAIRO REQUIRED IMPORTED_TARGET cairo)

add_library(koop_draw STATIC
  curves.cpp
  figure.cpp
  heatmap.cpp
  picture.cpp
  scene_painter.cpp
  subprocess.cpp
  ticks.cpp
  video.cpp
)
target_link_libraries(koop_draw PUBLIC koop::envs PkgConfig::CAIRO fmt::fmt)
koop_target(koop_draw)
koop_include_root(koop_draw tools PUBLIC)
