# koop::envs — environments on Eigen, Box2D and double-precision Bullet (never tape/, nn/ or rl/).
add_library(koop_envs
  env.cpp
  registry.cpp
  worker_pool.cpp
  vec_env.cpp
  pendulum.cpp
  pivoting.cpp
  block2d.cpp
  button_cloth.cpp
  button.cpp
  deformable_world.cpp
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
  hopper.cpp
)
# Bullet's headers are included by inverted_pendulum.cpp and the locomotor .cpp files only, so its precision flag
# stays private to this target; Box2D's by the walker's .cpp files only.
target_link_libraries(koop_envs PUBLIC koop_core Threads::Threads PRIVATE box2d::box2d koop::bullet_float64)
koop_library(koop_envs envs INTERNAL bullet_settings.hpp deformable_world.hpp locomotor_world.hpp walker_world.hpp)
# Bullet's deformable solver headers (btModifiedGramSchmidt) trip GCC 12's -Wmaybe-uninitialized once inlined.
# deformable_world.hpp silences it around its Bullet includes, which only works where they come first: on their own,
# not in the unity file after the other Bullet envs.
set_source_files_properties(button.cpp deformable_world.cpp PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)
