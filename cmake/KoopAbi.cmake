# Measures what KOOP_ABI_FLAGS make of Eigen's layout, and writes core/abi_config.hpp, which core/eigen.hpp checks
# every program that includes koop against.
set(probe_dir ${PROJECT_BINARY_DIR}/abi-probe)
file(WRITE ${probe_dir}/probe.cpp [=[
#include <Eigen/Core>
#include <cstdio>
int main() {
  std::printf("%d;%d;%d", int(EIGEN_MAX_ALIGN_BYTES), int(EIGEN_MAX_STATIC_ALIGN_BYTES), int(sizeof(Eigen::Index)));
}
]=])
try_run(probe_ran probe_built ${probe_dir} ${probe_dir}/probe.cpp
  COMPILE_DEFINITIONS ${KOOP_ABI_FLAGS}
  LINK_LIBRARIES Eigen3::Eigen
  COMPILE_OUTPUT_VARIABLE probe_log
  RUN_OUTPUT_VARIABLE probe_out)
if(NOT probe_built OR NOT probe_ran EQUAL 0)
  message(FATAL_ERROR "koop: cannot measure Eigen's alignment with the flags '${KOOP_ABI_FLAGS}':\n${probe_log}")
endif()
list(GET probe_out 0 KOOP_EIGEN_MAX_ALIGN_BYTES)
list(GET probe_out 1 KOOP_EIGEN_MAX_STATIC_ALIGN_BYTES)
list(GET probe_out 2 KOOP_EIGEN_INDEX_BYTES)
if(KOOP_ABI_FLAGS)
  string(REPLACE ";" " " KOOP_ABI_FLAGS_TEXT "${KOOP_ABI_FLAGS}")
else()
  set(KOOP_ABI_FLAGS_TEXT "no vector flags (portable)")
endif()
configure_file(${PROJECT_SOURCE_DIR}/core/abi_config.hpp.in ${PROJECT_BINARY_DIR}/generated/core/abi_config.hpp @ONLY)
message(STATUS "koop: Eigen alignment ${KOOP_EIGEN_MAX_ALIGN_BYTES} bytes (${KOOP_ABI_FLAGS_TEXT})")
