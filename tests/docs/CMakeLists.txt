# The docs, checked against the code: every C++ snippet of the READMEs compiles in its context (contexts/), and every
# koop command line in them names a subcommand and flags that exist (commands_test.sh).
set(koop_docs README.md core/README.md tape/README.md nn/README.md koopman/README.md envs/README.md rl/README.md
    il/README.md tools/README.md tests/README.md docs/README.md docs/design.md docs/results.md)
set(docs_paths)
foreach(doc IN LISTS koop_docs)
  if(EXISTS ${PROJECT_SOURCE_DIR}/${doc})
    list(APPEND docs_paths ${PROJECT_SOURCE_DIR}/${doc})
  endif()
endforeach()
file(GLOB docs_contexts ${CMAKE_CURRENT_SOURCE_DIR}/contexts/*.cpp)
# Re-extracted whenever a README or a context changes.
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${docs_paths} ${docs_contexts}
                                                                 ${CMAKE_CURRENT_SOURCE_DIR}/extract_snippets.py)
find_program(KOOP_PYTHON NAMES python3 REQUIRED)
set(snippets_dir ${CMAKE_CURRENT_BINARY_DIR}/snippets)
execute_process(COMMAND ${KOOP_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/extract_snippets.py ${snippets_dir}
                        ${PROJECT_SOURCE_DIR} ${koop_docs}
                RESULT_VARIABLE extracted)
if(NOT extracted EQUAL 0)
  message(FATAL_ERROR "tests/docs: extracting the README snippets failed")
endif()
file(GLOB docs_snippets ${snippets_dir}/*.cpp)
# Compiled when the test runs (not by `all`), at -O0: what is checked is that they compile against the API.
add_library(docs_snippets OBJECT EXCLUDE_FROM_ALL ${docs_snippets})
target_link_libraries(docs_snippets PRIVATE koop::koop)
koop_target(docs_snippets)
target_compile_options(docs_snippets PRIVATE -O0 -Wno-unused-variable -Wno-unused-but-set-variable)
set_target_properties(docs_snippets PROPERTIES UNITY_BUILD OFF)
add_test(NAME docs_snippets COMMAND ${CMAKE_COMMAND} --build ${PROJECT_BINARY_DIR} --target docs_snippets)
set_tests_properties(docs_snippets PROPERTIES LABELS docs RESOURCE_LOCK koop_build_tree)

add_test(NAME docs_commands COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/commands_test.sh $<TARGET_FILE:koop>
                                    ${PROJECT_SOURCE_DIR} ${koop_docs})
set_tests_properties(docs_commands PROPERTIES LABELS docs)
