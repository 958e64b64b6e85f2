koop_test(tape_tests LABEL tape
  SOURCES tape_test.cpp ops_test.cpp solve_test.cpp gradcheck_test.cpp operators_test.cpp
          custom_op_test.cpp arena_test.cpp
  LIBS koop::tape)
# Counts heap allocations by interposing malloc, which AddressSanitizer also does: run only in normal builds.
koop_test(tape_alloc_tests LABEL "tape;alloc" SOURCES alloc_test.cpp ${KOOP_TESTS_DIR}/alloc_counter.cpp LIBS koop::tape)
