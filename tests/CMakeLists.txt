# doctest suites, one executable per library folder, laid out like the source tree.
find_package(doctest REQUIRED)

set(KOOP_TESTS_DIR ${CMAKE_CURRENT_SOURCE_DIR})
add_library(koop_test_main STATIC test_main.cpp)
target_link_libraries(koop_test_main PUBLIC doctest::doctest)

# What tools/test.sh builds in the sanitizer build: every suite but the allocation counts (and the programs the
# command-line tests drive), not the examples or the package checks, which run in the Release build.
add_custom_target(sanitizer_suite)

# koop_test(<name> LABEL <label> SOURCES <files...> LIBS <targets...> [SPLIT_OFF <file.cpp>]): a doctest executable
# registered with ctest; SPLIT_OFF registers that file's test cases as a second test, <name>_<file>, so that a
# long suite runs on two cores under ctest -j.
function(koop_test name)
  cmake_parse_arguments(T "" "LABEL;SPLIT_OFF" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE koop_test_main ${T_LIBS})
  koop_target(${name})
  target_include_directories(${name} PRIVATE ${KOOP_TESTS_DIR})
  if(T_SPLIT_OFF)
    get_filename_component(part ${T_SPLIT_OFF} NAME_WE)
    add_test(NAME ${name} COMMAND ${name} --source-file-exclude=*/${T_SPLIT_OFF})
    add_test(NAME ${name}_${part} COMMAND ${name} --source-file=*/${T_SPLIT_OFF})
    set_tests_properties(${name}_${part} PROPERTIES LABELS "${T_LABEL}")
  else()
    add_test(NAME ${name} COMMAND ${name})
  endif()
  set_tests_properties(${name} PROPERTIES LABELS "${T_LABEL}")
  if(NOT name MATCHES "_alloc_tests$")
    add_dependencies(sanitizer_suite ${name})
  endif()
endfunction()

foreach(dir core tape nn koopman envs rl il tools fuzz package docs)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
