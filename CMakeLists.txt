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
option(KOOP_NATIVE "Tune for the build machine (-march=native); programs using koop then need the same flags" OFF)
option(KOOP_WERROR "Treat warnings in koop's own code as errors (on in CI and tools/setup.sh)" OFF)
option(KOOP_BUILD_TESTS "Build the doctest suites" ON)
option(KOOP_UNITY "Compile each target as one translation unit (a fast fresh build; an edit recompiles its target)" OFF)

include(cmake/KoopTarget.cmake)
if(KOOP_BUILD_TESTS)
  enable_testing()  # before any add_subdirectory: tools/examples registers its programs as tests too
endif()

# What the libraries need; koopConfig.cmake finds the same for a program built against an installed koop.
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(fmt REQUIRED)
find_package(Threads REQUIRED)
find_package(box2d REQUIRED)
find_package(tomlplusplus REQUIRED)
include(cmake/KoopBullet.cmake)
if(NOT KOOP_BULLET_FOUND)
  message(FATAL_ERROR "koop: Bullet's double-precision libraries were not found (Debian: apt-get install libbullet-dev)")
endif()

# What the ABI flags make of Eigen (core/abi_config.hpp), and the allocator setting every koop user shares.
include(cmake/KoopAbi.cmake)

# Each library folder is a target; they are added in dependency order (docs/design.md §2).
foreach(dir core tape nn koopman envs rl il)
  add_subdirectory(${dir})
endforeach()

# koop::koop: every library at once.
add_library(koop_all INTERFACE)
target_link_libraries(koop_all INTERFACE koop_il)
set_target_properties(koop_all PROPERTIES EXPORT_NAME koop)
add_library(koop::koop ALIAS koop_all)
install(TARGETS koop_all EXPORT koopTargets)

add_subdirectory(tools)
include(cmake/KoopPackage.cmake)

if(KOOP_BUILD_TESTS)
  add_subdirectory(tests)
endif()
