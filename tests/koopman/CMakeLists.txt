koop_test(koopman_tests LABEL koopman
  SOURCES riccati_test.cpp riccati_blocks_test.cpp block_kernels_test.cpp small_kernels_test.cpp
    block_dynamics_test.cpp koopman_test.cpp losses_test.cpp
    gradcheck_registry_test.cpp
  LIBS koop::koopman)
koop_test(koopman_alloc_tests LABEL "koopman;alloc"
  SOURCES alloc_test.cpp ${KOOP_TESTS_DIR}/alloc_counter.cpp
  LIBS koop::koopman)

# The Riccati nodes' kernels at the narrower vector widths too. A native build runs only the machine's own width
# (512 bits here), while a default build runs SSE2's: these suites compile the header-only kernels and their tests
# for AVX2 (4 doubles a packet) and SSE2 (2), with Eigen's alignment pinned to the library's so that the layout
# check passes, and link nothing of koop's compiled code, whose copies of the same inline functions are built for
# the machine's width.
file(STRINGS ${PROJECT_BINARY_DIR}/generated/koop/core/abi_config.hpp koop_align REGEX "define KOOP_EIGEN_MAX_ALIGN_BYTES ")
if(KOOP_NATIVE AND koop_align MATCHES " 64$")
  foreach(width IN ITEMS avx2 sse2)
    set(name koopman_kernels_${width}_tests)
    add_executable(${name} block_kernels_test.cpp small_kernels_test.cpp)
    target_link_libraries(${name} PRIVATE koop_test_main Eigen3::Eigen fmt::fmt)
    koop_target(${name})
    foreach(folder IN ITEMS core tape koopman)
      koop_include_root(${name} ${folder} PRIVATE)
    endforeach()
    target_include_directories(${name} PRIVATE ${KOOP_TESTS_DIR} ${PROJECT_BINARY_DIR}/generated)
    target_compile_definitions(${name} PRIVATE ${KOOP_EIGEN_DEFINITIONS} EIGEN_MAX_ALIGN_BYTES=64
                                               EIGEN_MAX_STATIC_ALIGN_BYTES=64)
    if(width STREQUAL "avx2")
      target_compile_options(${name} PRIVATE -march=native -mno-avx512f)
    else()
      target_compile_options(${name} PRIVATE -march=native -mno-avx)
    endif()
    add_test(NAME ${name} COMMAND ${name})
    set_tests_properties(${name} PROPERTIES LABELS koopman)
    add_dependencies(sanitizer_suite ${name})
  endforeach()
endif()
