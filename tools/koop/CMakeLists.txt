add_executable(koop main.cpp train_cmd.cpp eval_cmd.cpp gradcheck_cmd.cpp bench_cmd.cpp plot_cmd.cpp render_cmd.cpp envcheck_cmd.cpp)
target_link_libraries(koop PRIVATE koop::tape koop::nn koop::koopman koop::rl koop_bench koop_draw CLI11::CLI11)
koop_target(koop)
set_target_properties(koop PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
