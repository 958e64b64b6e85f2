# Deterministic mutation fuzzing of the readers of untrusted files: the TOML config loader, the checkpoint reader
# and the sweep's grid file (written and read back). A few seconds per run (KOOP_FUZZ_SECONDS, KOOP_FUZZ_ITERATIONS
# raise it); the corpus lives in corpus/.
koop_test(fuzz_tests LABEL fuzz SOURCES fuzz_test.cpp LIBS koop::rl koop_sweep_grid)
target_compile_definitions(fuzz_tests PRIVATE KOOP_FUZZ_CORPUS="${CMAKE_CURRENT_SOURCE_DIR}/corpus")
