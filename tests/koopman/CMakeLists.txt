koop_test(koopman_tests LABEL koopman
  SOURCES riccati_test.cpp riccati_blocks_test.cpp block_kernels_test.cpp block_dynamics_test.cpp koopman_test.cpp
    losses_test.cpp
    gradcheck_registry_test.cpp
  LIBS koop::koopman)
koop_test(koopman_alloc_tests LABEL "koopman;alloc"
  SOURCES alloc_test.cpp ${KOOP_TESTS_DIR}/alloc_counter.cpp
  LIBS koop::koopman)
