# The installed package: `cmake --install build --prefix P` puts the headers under P/include/koop, the libraries
# under P/lib, and koopConfig.cmake (find_package(koop)) and koop.pc (pkg-config) where those tools look.
include(CMakePackageConfigHelpers)
set(KOOP_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/koop)

install(EXPORT koopTargets NAMESPACE koop:: DESTINATION ${KOOP_CMAKE_DIR})
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/koopConfig.cmake.in
  ${PROJECT_BINARY_DIR}/package/koopConfig.cmake INSTALL_DESTINATION ${KOOP_CMAKE_DIR})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/package/koopConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/package/koopConfig.cmake ${PROJECT_BINARY_DIR}/package/koopConfigVersion.cmake
              ${PROJECT_SOURCE_DIR}/cmake/KoopBullet.cmake
        DESTINATION ${KOOP_CMAKE_DIR})

# pkg-config: the libraries are static, so their own dependencies are listed in Libs.
# The prefix is found from the file's own place, so the package works wherever --prefix puts it.
list(TRANSFORM KOOP_EIGEN_DEFINITIONS PREPEND -D OUTPUT_VARIABLE koop_pc_definitions)
string(REPLACE ";" " " KOOP_PC_CFLAGS "${KOOP_ABI_FLAGS};${koop_pc_definitions}")
string(STRIP "${KOOP_PC_CFLAGS}" KOOP_PC_CFLAGS)
string(REGEX REPLACE "[^/]+" ".." KOOP_PC_UP "${CMAKE_INSTALL_LIBDIR}/pkgconfig")
get_filename_component(KOOP_PC_BULLET_DIR "${KOOP_BulletDynamics_F64}" DIRECTORY)
configure_file(${PROJECT_SOURCE_DIR}/cmake/koop.pc.in ${PROJECT_BINARY_DIR}/package/koop.pc @ONLY)
install(FILES ${PROJECT_BINARY_DIR}/package/koop.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
