# koop::bullet_float64: Bullet in double precision, as pybullet builds it. Debian ships the float64 libraries beside
# the float ones with a config file of their own. Sets KOOP_BULLET_FOUND; used by the build and by koopConfig.cmake.
set(KOOP_BULLET_FOUND FALSE)
if(TARGET koop::bullet_float64)
  set(KOOP_BULLET_FOUND TRUE)
  return()
endif()
find_package(Bullet QUIET CONFIG CONFIGS BulletConfig-float64.cmake)
if(NOT Bullet_FOUND)
  return()
endif()
set(koop_bullet_libs "")
foreach(lib BulletSoftBody BulletDynamics BulletCollision LinearMath)
  find_library(KOOP_${lib}_F64 NAMES ${lib}-float64 HINTS ${BULLET_ROOT_DIR}/${BULLET_LIBRARY_DIRS})
  if(NOT KOOP_${lib}_F64)
    return()
  endif()
  list(APPEND koop_bullet_libs ${KOOP_${lib}_F64})
endforeach()
add_library(koop::bullet_float64 INTERFACE IMPORTED)
set_target_properties(koop::bullet_float64 PROPERTIES
  INTERFACE_LINK_LIBRARIES "${koop_bullet_libs}"
  INTERFACE_INCLUDE_DIRECTORIES "${BULLET_ROOT_DIR}/${BULLET_INCLUDE_DIR}"
  INTERFACE_COMPILE_DEFINITIONS BT_USE_DOUBLE_PRECISION)
set(KOOP_BULLET_FOUND TRUE)
