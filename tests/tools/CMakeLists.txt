# The koop binary end to end, driven the way a user drives it.
add_test(NAME cli_tests COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh $<TARGET_FILE:koop>)
set_tests_properties(cli_tests PROPERTIES LABELS tools)
