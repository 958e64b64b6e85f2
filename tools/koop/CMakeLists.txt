# The sweep's grid (its reader, writer, names and table) is a library of its own, so that its tests and the fuzz
# target exercise the code the command runs.
add_library(koop_sweep_grid STATIC sweep_grid.cpp)
target_link_libraries(koop_sweep_grid PUBLIC koop::rl PRIVATE tomlplusplus::tomlplusplus)
koop_target(koop_sweep_grid)
koop_include_root(koop_sweep_grid tools PUBLIC)

add_executable(koop main.cpp train_cmd.cpp eval_cmd.cpp gradcheck_cmd.cpp bench_cmd.cpp plot_cmd.cpp render_cmd.cpp
                    envcheck_cmd.cpp sweep_cmd.cpp export_cmd.cpp policy_header.cpp
                    imitate_cmd.cpp cost_to_go_cmd.cpp bench_mpc.cpp)
target_link_libraries(koop PRIVATE koop::rl koop::il koop_bench koop_draw koop_sweep_grid CLI11::CLI11
                                   tomlplusplus::tomlplusplus)
# Open MPI is optional: with it, `mpirun -np R koop sweep` shares one grid out over R ranks.
find_package(MPI COMPONENTS CXX QUIET)
if(MPI_CXX_FOUND)
  target_link_libraries(koop PRIVATE MPI::MPI_CXX)
  target_compile_definitions(koop PRIVATE KOOP_HAVE_MPI)
endif()
koop_target(koop)
koop_include_root(koop tools PRIVATE)
set_target_properties(koop PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
install(TARGETS koop RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
