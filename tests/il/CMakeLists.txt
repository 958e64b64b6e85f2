koop_test(il_tests LABEL il
  SOURCES value_iteration_test.cpp behaviour_cloning_test.cpp nn_dynamics_test.cpp box_qp_test.cpp ilqr_test.cpp
          ilqr_gradient_test.cpp
  LIBS koop::il)
# COST: see tests/rl/CMakeLists.txt.
set_tests_properties(il_tests PROPERTIES COST 16)
