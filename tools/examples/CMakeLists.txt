# Programs written only against the public API, as a user's own would be. Built two ways: inside koop's build
# (and run by CI as tests), and on their own against an installed koop, which is how CI checks the package:
#   cmake -S tools/examples -B build-examples -DCMAKE_PREFIX_PATH=<koop's install prefix>
cmake_minimum_required(VERSION 3.25)
if(CMAKE_SOURCE_DIR STREQUAL CMAKE_CURRENT_SOURCE_DIR)
  project(koop_examples LANGUAGES CXX)
  set(CMAKE_CXX_STANDARD 20)
  set(CMAKE_CXX_STANDARD_REQUIRED ON)
  if(NOT CMAKE_BUILD_TYPE)
    set(CMAKE_BUILD_TYPE Release)
  endif()
  find_package(koop 0.1 REQUIRED)
endif()

add_executable(koopman_pendulum koopman_pendulum.cpp)
target_link_libraries(koopman_pendulum PRIVATE koop::koopman)
add_executable(ppo_pendulum ppo_pendulum.cpp)
target_link_libraries(ppo_pendulum PRIVATE koop::rl)

if(COMMAND koop_target)
  koop_target(koopman_pendulum)
  koop_target(ppo_pendulum)
  if(KOOP_BUILD_TESTS)
    add_test(NAME example_koopman_pendulum COMMAND koopman_pendulum 300)
    add_test(NAME example_ppo_pendulum COMMAND ppo_pendulum 2 WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
    set_tests_properties(example_koopman_pendulum example_ppo_pendulum PROPERTIES LABELS examples)
  endif()
endif()
