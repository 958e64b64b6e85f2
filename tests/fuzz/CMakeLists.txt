# Deterministic mutation fuzzing of the two readers of untrusted files: the TOML config loader and the checkpoint
# reader. A few seconds per run (KOOP_FUZZ_SECONDS, KOOP_FUZZ_ITERATIONS raise it); the corpus lives in corpus/.
koop_test(fuzz_tests LABEL fuzz SOURCES fuzz_test.cpp LIBS koop::rl)
target_compile_definitions(fuzz_tests PRIVATE KOOP_FUZZ_CORPUS="${CMAKE_CURRENT_SOURCE_DIR}/corpus")
