koop_test(il_tests LABEL il SOURCES value_iteration_test.cpp behaviour_cloning_test.cpp LIBS koop::il)
