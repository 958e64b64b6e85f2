find_package(CLI11 REQUIRED)
find_package(benchmark REQUIRED)

add_subdirectory(bench)
add_subdirectory(draw)
add_subdirectory(koop)
add_subdirectory(examples)
