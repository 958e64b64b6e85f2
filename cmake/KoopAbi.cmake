# Measures what KOOP_ABI_FLAGS make of Eigen's layout, and writes core/abi_config.hpp, which core/eigen.hpp checks
# every program that includes koop against.
set(probe_dir ${PROJECT_BINARY_DIR}/abi-probe)
file(WRITE ${probe_dir}/probe.cpp [=[
#include <Eigen/Core>
#include <cstdio>
int main() {
  std::printf("%d;%d;%d;%d", int(EIGEN_MAX_ALIGN_BYTES), int(EIGEN_MAX_STATIC_ALIGN_BYTES), int(sizeof(Eigen::Index)),
              int(EIGEN_DEFAULT_ALIGN_BYTES == 0 || EIGEN_MALLOC_ALREADY_ALIGNED));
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
list(GET probe_out 3 KOOP_EIGEN_PLAIN_MALLOC)
# Eigen frees a heap matrix with the allocator it was made with: plain malloc where it trusts malloc's alignment,
# else its own over-allocating one. It decides per translation unit, and flags the ABI check cannot see change the
# choice (-fsanitize=address, EIGEN_MAX_ALIGN_BYTES under vector flags): a matrix made on one side and freed on the
# other then corrupts the heap. The choice this build measured goes with koop::core and koop.pc, so the library and
# every program built with the package's flags make the same one; core/eigen.hpp refuses a program that differs.
list(APPEND KOOP_EIGEN_DEFINITIONS EIGEN_MALLOC_ALREADY_ALIGNED=${KOOP_EIGEN_PLAIN_MALLOC})
if(KOOP_ABI_FLAGS)
  string(REPLACE ";" " " KOOP_ABI_FLAGS_TEXT "${KOOP_ABI_FLAGS}")
else()
  set(KOOP_ABI_FLAGS_TEXT "no vector flags (portable)")
endif()
configure_file(${PROJECT_SOURCE_DIR}/core/abi_config.hpp.in ${PROJECT_BINARY_DIR}/generated/koop/core/abi_config.hpp @ONLY)
message(STATUS "koop: Eigen alignment ${KOOP_EIGEN_MAX_ALIGN_BYTES} bytes, plain malloc ${KOOP_EIGEN_PLAIN_MALLOC} "
               "(${KOOP_ABI_FLAGS_TEXT})")
