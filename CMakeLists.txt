cmake_minimum_required(VERSION 3.25)
project(koop VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(KOOP_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(KOOP_NATIVE "Tune for the build machine (-march=native)" OFF)
option(KOOP_BUILD_TESTS "Build the doctest suites" ON)

include(cmake/KoopTarget.cmake)
if(KOOP_BUILD_TESTS)
  enable_testing()  # before any add_subdirectory: tools/examples registers its programs as tests too
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(fmt REQUIRED)

# Each library folder is a target; they are added in dependency order (DESIGN.md section 2).
foreach(dir tape nn koopman envs rl)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()

add_subdirectory(tools)

if(KOOP_BUILD_TESTS)
  add_subdirectory(tests)
endif()
