# Programs written only against the public API, built and run by CI as a check that the API reads well.
add_executable(koopman_pendulum koopman_pendulum.cpp)
target_link_libraries(koopman_pendulum PRIVATE koop::koopman)
koop_target(koopman_pendulum)
if(KOOP_BUILD_TESTS)
  add_test(NAME example_koopman_pendulum COMMAND koopman_pendulum 300)
  set_tests_properties(example_koopman_pendulum PROPERTIES LABELS examples)
endif()
