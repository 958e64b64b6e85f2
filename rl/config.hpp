#pragma once
// A training run's settings: built-in defaults, then the env's shipped config (configs/NAME.toml), then the user's
// --config file, then --set key=value overrides. Every key is known in advance: an unknown key or a wrong type
// is an error naming the file and line.

#include <cstdint>
#include <string>
#include <vector>

#include "envs/registry.hpp"
#include "rl/actor_critic.hpp"
#include "rl/ppo.hpp"

namespace koop::rl {

struct TrainConfig {
  TrainConfig() { policy.kind = PolicyKind::Koopman; }  // koop's default job: a Koopman policy on the walker

  std::string env = "BipedalWalker";
  envs::EnvOptions env_options;  ///< [env.options] in TOML, "env.options.NAME=value" on the command line
  ActorCriticDef policy;
  PpoConfig ppo;
  std::string algo = "ppo";
  std::uint64_t seed = 1;
  int threads = 1;              ///< env-stepping threads
  int checkpoint_every = 10;    ///< iterations between checkpoints
  int eval_episodes = 10;       ///< deterministic episodes for the summary at the end (0: none)
};

/// Applies a TOML document; `source` (a path, or "<built-in NAME>") names it in errors.
void apply_toml(TrainConfig& c, const std::string& text, const std::string& source);
/// Reads and applies a TOML file; throws koop::Error if it is unreadable or malformed.
void apply_toml_file(TrainConfig& c, const std::string& path);
/// Applies one "key=value" override, e.g. "ppo.num_envs=8" or "policy.actor_hidden=[64,64]".
void apply_override(TrainConfig& c, const std::string& assignment);
/// The fully resolved configuration, as TOML that apply_toml reads back to the same settings.
std::string to_toml(const TrainConfig& c);
/// Every key, "section.name", in the order to_toml writes them.
std::vector<std::string> config_keys();
/// The shipped default config of an env (configs/NAME.toml, compiled in), or "" if there is none.
std::string builtin_config(const std::string& env);
/// Names of the shipped configs.
std::vector<std::string> builtin_config_names();

}  // namespace koop::rl
