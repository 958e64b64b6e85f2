koop_test(envs_tests LABEL envs
  SOURCES env_test.cpp registry_test.cpp pendulum_test.cpp mpc_pendulum_test.cpp inverted_pendulum_test.cpp
          block2d_test.cpp pivoting_test.cpp button_test.cpp
          walker_terrain_test.cpp walker_world_test.cpp half_cheetah_test.cpp ant_test.cpp walker2d_test.cpp
          hopper_test.cpp locomotor_test.cpp worker_pool_test.cpp
          bipedal_walker_test.cpp vec_env_test.cpp vec_env_state_test.cpp random_actions_test.cpp
  LIBS koop::envs)
# Counts heap allocations by interposing malloc, which AddressSanitizer also does: run only in normal builds.
koop_test(envs_alloc_tests LABEL "envs;alloc" SOURCES alloc_test.cpp ${KOOP_TESTS_DIR}/alloc_counter.cpp LIBS koop::envs)
# COST: see tests/rl/CMakeLists.txt.
set_tests_properties(envs_tests PROPERTIES COST 50)
