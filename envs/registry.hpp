#pragma once
// Envs by name, with per-env options as strings (what a config file or a command line gives).

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "koop/envs/env.hpp"

namespace koop::envs {

/// Option name -> value, e.g. {"hardcore", "true"}.
using EnvOptions = std::map<std::string, std::string>;

/// A new env. Unknown names or options, and values that do not parse, throw EnvError naming the known ones.
/// Every env takes "max_episode_steps" (a positive integer) to change its time limit.
std::unique_ptr<Env> make_env(const std::string& name, const EnvOptions& options = {});

/// The registered names, sorted.
std::vector<std::string> env_names();

/// The options `name` takes besides max_episode_steps, with their defaults; throws EnvError for unknown names.
EnvOptions env_options(const std::string& name);

}  // namespace koop::envs
