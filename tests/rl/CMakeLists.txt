koop_test(rl_tests LABEL rl
  SOURCES gae_test.cpp ppo_loss_test.cpp normalize_test.cpp config_test.cpp ppo_test.cpp trainer_test.cpp
          shipped_configs_test.cpp sac_test.cpp block_dynamics_config_test.cpp
  LIBS koop::rl
  SPLIT_OFF shipped_configs_test.cpp)  # half of the suite's time: its own test, beside the rest under ctest -j
# Counts heap allocations by interposing malloc, which AddressSanitizer also does: run only in normal builds.
koop_test(rl_alloc_tests LABEL "rl;alloc" SOURCES alloc_test.cpp ${KOOP_TESTS_DIR}/alloc_counter.cpp LIBS koop::rl)
# COST: ctest -j starts the costliest tests first (about their seconds under the sanitizers); a fresh build has no
# timings of its own yet, and a long suite started last would leave a core idle at the end.
set_tests_properties(rl_tests_shipped_configs_test PROPERTIES COST 110)
set_tests_properties(rl_tests PROPERTIES COST 80)
