# Writes OUTPUT: a C++ file with every configs/*.toml and configs/*/*.toml as a string, named by its path under
# configs/ without ".toml" ("Pendulum", "paper/InvertedPendulum"), so `koop` carries its defaults with it.
file(GLOB_RECURSE configs RELATIVE "${CONFIG_DIR}" "${CONFIG_DIR}/*.toml")
list(SORT configs)
set(body "// Generated from configs/**.toml by cmake/EmbedConfigs.cmake; do not edit.\n#include <string>\n#include <utility>\n#include <vector>\n\nnamespace koop::rl {\nconst std::vector<std::pair<std::string, std::string>>& embedded_configs() {\n  static const std::vector<std::pair<std::string, std::string>> all = {\n")
foreach(rel ${configs})
  string(REGEX REPLACE "\\.toml$" "" name "${rel}")
  file(READ "${CONFIG_DIR}/${rel}" text)
  string(APPEND body "      {\"${name}\", R\"koopcfg(${text})koopcfg\"},\n")
endforeach()
string(APPEND body "  };\n  return all;\n}\n}  // namespace koop::rl\n")
file(WRITE "${OUTPUT}.tmp" "${body}")
execute_process(COMMAND ${CMAKE_COMMAND} -E copy_if_different "${OUTPUT}.tmp" "${OUTPUT}")
