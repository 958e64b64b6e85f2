# koop::envs — environments on Eigen, Box2D and double-precision Bullet (never tape/, nn/ or rl/).
find_package(box2d REQUIRED)
find_package(Threads REQUIRED)

# Bullet in double precision, as pybullet builds it: Debian ships the float64 libraries with their own config file.
find_package(Bullet REQUIRED CONFIG CONFIGS BulletConfig-float64.cmake)
set(koop_bullet_libs "")
foreach(lib LinearMath BulletCollision BulletDynamics)
  find_library(KOOP_${lib}_F64 NAMES ${lib}-float64 HINTS ${BULLET_ROOT_DIR}/${BULLET_LIBRARY_DIRS} REQUIRED)
  list(APPEND koop_bullet_libs ${KOOP_${lib}_F64})
endforeach()

add_library(koop_envs
  env.cpp
  registry.cpp
  worker_pool.cpp
  vec_env.cpp
  pendulum.cpp
  inverted_pendulum.cpp
  walker_terrain.cpp
  walker_world.cpp
  walker_lidar.cpp
  bipedal_walker.cpp
  walker_scene.cpp
  locomotor_world.cpp
  locomotor.cpp
  locomotor_scene.cpp
  half_cheetah.cpp
  ant.cpp
  walker2d.cpp
)
add_library(koop::envs ALIAS koop_envs)
target_link_libraries(koop_envs PUBLIC Eigen3::Eigen Threads::Threads PRIVATE box2d::box2d ${koop_bullet_libs})
# Bullet headers are included by inverted_pendulum.cpp and the locomotor .cpp files only, so its precision flag
# stays private to this target.
target_include_directories(koop_envs SYSTEM PRIVATE ${BULLET_ROOT_DIR}/${BULLET_INCLUDE_DIR})
target_compile_definitions(koop_envs PRIVATE BT_USE_DOUBLE_PRECISION)
koop_target(koop_envs)
