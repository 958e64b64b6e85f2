koop_test(core_tests LABEL core SOURCES atomic_file_test.cpp rng_test.cpp LIBS koop_core)
