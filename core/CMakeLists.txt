# koop::core — what every layer shares: the error type, the seeded RNG, atomic files, and Eigen with the ABI check.
add_library(koop_core atomic_file.cpp memory.cpp)
target_link_libraries(koop_core PUBLIC Eigen3::Eigen)
target_compile_options(koop_core PUBLIC ${KOOP_ABI_FLAGS})
target_compile_definitions(koop_core PUBLIC ${KOOP_EIGEN_DEFINITIONS})
target_include_directories(koop_core PUBLIC $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/generated>)
koop_library(koop_core core)
install(FILES ${PROJECT_BINARY_DIR}/generated/koop/core/abi_config.hpp DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/koop/core)
