# The shipped configs/*.toml, compiled in.
file(GLOB_RECURSE koop_configs CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/configs/*.toml)
set(embedded ${CMAKE_CURRENT_BINARY_DIR}/embedded_configs.cpp)
add_custom_command(OUTPUT ${embedded}
  COMMAND ${CMAKE_COMMAND} -DCONFIG_DIR=${PROJECT_SOURCE_DIR}/configs -DOUTPUT=${embedded}
          -P ${PROJECT_SOURCE_DIR}/cmake/EmbedConfigs.cmake
  DEPENDS ${koop_configs} ${PROJECT_SOURCE_DIR}/cmake/EmbedConfigs.cmake
  COMMENT "Embedding configs/*.toml")

add_library(koop_rl normalize.cpp gae.cpp actor_critic.cpp ppo.cpp replay_buffer.cpp sac.cpp config.cpp evaluate.cpp run.cpp run_dir.cpp trainer.cpp ${embedded})
target_link_libraries(koop_rl PUBLIC koop_koopman koop_envs PRIVATE tomlplusplus::tomlplusplus)
koop_library(koop_rl rl)
