# The layering of docs/design.md §2, enforced: a library folder sees only the folders it links, so each probe
# below, which includes a header of a folder its target does not link, must fail to compile (ctest WILL_FAIL). A
# control probe per target includes what it may, so a failure means the include and nothing else.
function(koop_layering_probe name target header expect_failure)
  set(source ${CMAKE_CURRENT_BINARY_DIR}/${name}.cpp)
  file(WRITE ${source} "#include \"${header}\"\nint koop_layering_probe_${name}() { return 0; }\n")
  add_library(${name} OBJECT EXCLUDE_FROM_ALL ${source})
  target_link_libraries(${name} PRIVATE ${target})
  add_test(NAME ${name} COMMAND ${CMAKE_COMMAND} --build ${PROJECT_BINARY_DIR} --target ${name})
  # One build of the tree at a time: the probes share its Makefiles.
  set_tests_properties(${name} PROPERTIES LABELS package WILL_FAIL ${expect_failure} RESOURCE_LOCK koop_build_tree)
endfunction()

koop_layering_probe(layering_core_sees_tape koop_core koop/tape/tape.hpp TRUE)
koop_layering_probe(layering_tape_sees_nn koop_tape koop/nn/linear.hpp TRUE)
koop_layering_probe(layering_nn_sees_koopman koop_nn koop/koopman/koopman_lqr.hpp TRUE)
koop_layering_probe(layering_envs_sees_tape koop_envs koop/tape/tape.hpp TRUE)
koop_layering_probe(layering_koopman_sees_envs koop_koopman koop/envs/env.hpp TRUE)
koop_layering_probe(layering_koopman_sees_rl koop_koopman koop/rl/ppo.hpp TRUE)
koop_layering_probe(layering_envs_control koop_envs koop/envs/env.hpp FALSE)
koop_layering_probe(layering_koopman_control koop_koopman koop/koopman/koopman_lqr.hpp FALSE)

# The installed package, used as a user uses it: install, build tools/examples on its own with find_package(koop),
# a pkg-config build, and the refusal of a program compiled with other vector flags.
add_test(NAME package_tests
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/package_test.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR} ${CMAKE_CXX_COMPILER})
set_tests_properties(package_tests PROPERTIES LABELS package TIMEOUT 900 RUN_SERIAL TRUE)
