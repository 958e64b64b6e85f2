koop_test(nn_tests LABEL nn
  SOURCES init_test.cpp linear_test.cpp optim_test.cpp archive_test.cpp archive_fuzz_test.cpp
  LIBS koop::nn)
