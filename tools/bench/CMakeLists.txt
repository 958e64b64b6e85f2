# Benchmark suites run by `koop bench SUITE`. One file per suite; suites.cpp lists them.
add_library(koop_bench STATIC harness.cpp suites.cpp tape_bench.cpp envs_bench.cpp)
target_link_libraries(koop_bench PUBLIC koop::tape benchmark::benchmark fmt::fmt)
target_link_libraries(koop_bench PUBLIC koop::envs)
koop_target(koop_bench)
