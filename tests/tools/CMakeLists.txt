# The koop binary end to end, driven the way a user drives it.
add_test(NAME cli_tests COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh $<TARGET_FILE:koop>)
set_tests_properties(cli_tests PROPERTIES LABELS tools)

# koop train under signals, concurrent runs, killed runs and hostile paths.
add_test(NAME run_safety_tests COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run_safety_test.sh $<TARGET_FILE:koop>)
set_tests_properties(run_safety_tests PROPERTIES LABELS tools TIMEOUT 300)

# koop plot and koop render end to end: pictures and videos from tiny runs, and their one-line errors.
add_test(NAME plot_render_tests COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/plot_render_test.sh $<TARGET_FILE:koop>)
set_tests_properties(plot_render_tests PROPERTIES LABELS tools)

koop_test(draw_tests LABEL tools SOURCES draw_test.cpp LIBS koop_draw)

# koop sweep end to end: a grid of tiny runs, resume, the table, two MPI ranks.
add_test(NAME sweep_tests COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/sweep_test.sh $<TARGET_FILE:koop>)
set_tests_properties(sweep_tests PROPERTIES LABELS tools)

# koop export end to end: every policy kind exported, compiled as a strict C++17 program with the system compiler
# and compared with koop's own deterministic actions (export_reference) on 1000 states.
add_executable(export_reference export_reference.cpp)
target_link_libraries(export_reference PRIVATE koop::rl)
koop_target(export_reference)
add_dependencies(sanitizer_suite koop export_reference)  # the programs these tests drive
add_test(NAME export_tests COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/export_test.sh $<TARGET_FILE:koop>
                                   $<TARGET_FILE:export_reference> ${CMAKE_CXX_COMPILER})
set_tests_properties(export_tests PROPERTIES LABELS tools TIMEOUT 300)

# koop imitate and koop cost-to-go end to end: tiny behaviour-cloning runs whose checkpoints koop eval reads.
add_test(NAME imitate_tests COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/imitate_test.sh $<TARGET_FILE:koop>)
set_tests_properties(imitate_tests PROPERTIES LABELS tools)

if(KOOP_SANITIZE)
  # Every command drives the koop binary, and most of them draw (cairo, fontconfig): the same suppressions for all.
  set_tests_properties(cli_tests run_safety_tests plot_render_tests sweep_tests export_tests imitate_tests PROPERTIES
    ENVIRONMENT "LSAN_OPTIONS=suppressions=${CMAKE_CURRENT_SOURCE_DIR}/lsan.supp:print_suppressions=0")
endif()
# COST: see tests/rl/CMakeLists.txt.
set_tests_properties(export_tests PROPERTIES COST 26)
set_tests_properties(plot_render_tests PROPERTIES COST 21)
set_tests_properties(run_safety_tests cli_tests PROPERTIES COST 20)
set_tests_properties(sweep_tests PROPERTIES COST 19)

# The sweep's grid: sweep.toml round trips, names that stay inside the sweep, repeats and collisions refused.
koop_test(sweep_grid_tests LABEL tools SOURCES sweep_grid_test.cpp LIBS koop_sweep_grid)
