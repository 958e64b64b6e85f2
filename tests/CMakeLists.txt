# doctest suites, one executable per library folder, laid out like the source tree.
find_package(doctest REQUIRED)

set(KOOP_TESTS_DIR ${CMAKE_CURRENT_SOURCE_DIR})
add_library(koop_test_main STATIC test_main.cpp)
target_link_libraries(koop_test_main PUBLIC doctest::doctest)

# koop_test(<name> LABEL <label> SOURCES <files...> LIBS <targets...>): a doctest executable registered with ctest.
function(koop_test name)
  cmake_parse_arguments(T "" "LABEL" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE koop_test_main ${T_LIBS})
  koop_target(${name})
  target_include_directories(${name} PRIVATE ${KOOP_TESTS_DIR})
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES LABELS "${T_LABEL}")
endfunction()

foreach(dir tape nn koopman envs rl il tools fuzz package)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
