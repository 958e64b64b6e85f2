# Benchmark suites run by `koop bench SUITE`. One file per suite; suites.cpp lists them.
add_library(koop_bench STATIC harness.cpp suites.cpp tape_bench.cpp envs_bench.cpp koopman_bench.cpp sac_bench.cpp
  riccati_grid.cpp fma_peak.cpp)
target_link_libraries(koop_bench PUBLIC koop::tape benchmark::benchmark fmt::fmt)
target_link_libraries(koop_bench PUBLIC koop::envs)
target_link_libraries(koop_bench PUBLIC koop::koopman)
target_link_libraries(koop_bench PUBLIC koop::rl)
set_source_files_properties(koopman_bench.cpp PROPERTIES
  COMPILE_DEFINITIONS KOOP_TORCH_SCRIPT="${CMAKE_CURRENT_SOURCE_DIR}/koopman_torch.py")
koop_target(koop_bench)
koop_include_root(koop_bench tools PUBLIC)
