add_executable(koop main.cpp train_cmd.cpp eval_cmd.cpp gradcheck_cmd.cpp bench_cmd.cpp plot_cmd.cpp render_cmd.cpp
                    envcheck_cmd.cpp sweep_cmd.cpp sweep_grid.cpp export_cmd.cpp policy_header.cpp
                    imitate_cmd.cpp cost_to_go_cmd.cpp bench_mpc.cpp)
target_link_libraries(koop PRIVATE koop::rl koop::il koop_bench koop_draw CLI11::CLI11 tomlplusplus::tomlplusplus)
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
