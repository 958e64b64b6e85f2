#pragma once
// A training run's settings: built-in defaults, then the env's shipped config (configs/NAME.toml), then the user's
// --config file, then --set key=value overrides. Every key is known in advance, with the range of values it
// accepts: an unknown key, a wrong type or a value out of range is an error naming the file, the line, the key and
// the range, before anything is narrowed into the type that stores it.

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "koop/envs/registry.hpp"
#include "koop/rl/actor_critic.hpp"
#include "koop/rl/ppo.hpp"
#include "koop/rl/sac.hpp"

namespace koop::rl {

/// What the trainer does when the policy diverges (a non-finite parameter or action, or a rollout that fails on
/// one). Either way the run ends there, its checkpoints hold its last finite state and summary.json the cause;
/// `fail` makes `koop train` exit with status 3, `stop` with 0 (for sweeps that count a diverged run as a result).
enum class OnDivergence { Fail, Stop };

struct TrainConfig {
  TrainConfig() { policy.kind = PolicyKind::Koopman; }  // koop's default job: a Koopman policy on the walker

  std::string env = "BipedalWalker";
  envs::EnvOptions env_options;  ///< [env.options] in TOML, "env.options.NAME=value" on the command line
  ActorCriticDef policy;
  PpoConfig ppo;
  SacConfig sac;
  std::string algo = "ppo";   ///< ppo or sac
  std::uint64_t seed = 1;
  int threads = 1;              ///< env-stepping threads
  int checkpoint_every = 10;    ///< iterations between checkpoints
  int eval_episodes = 10;       ///< deterministic episodes for the summary at the end (0: none)
  OnDivergence on_divergence = OnDivergence::Fail;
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
/// Every key with the values it accepts ("an integer in [1, 4096]"), in the order of config_keys().
std::vector<std::pair<std::string, std::string>> config_key_ranges();
/// Checks the limits that involve several keys (each key's own range is checked when it is set): the steps of an
/// iteration, their split into minibatches, the iteration count, the Riccati recursion's size, SAC's batch and
/// iteration against its envs. Throws koop::Error naming the keys.
void validate(const TrainConfig& c);
/// The run's total env steps: ppo.total_steps or sac.total_steps, after train.algo.
std::int64_t total_steps(const TrainConfig& c);
/// The key that holds the run's total env steps ("ppo.total_steps" or "sac.total_steps").
std::string total_steps_key(const TrainConfig& c);
/// The key that holds the number of envs ("ppo.num_envs" or "sac.num_envs").
std::string num_envs_key(const TrainConfig& c);
/// The keys whose values differ between two configs ("env.options" for any env option), in config_keys() order.
std::vector<std::string> differing_keys(const TrainConfig& a, const TrainConfig& b);
/// The shipped default config of an env (configs/NAME.toml, compiled in), or "" if there is none.
std::string builtin_config(const std::string& env);
/// Names of the shipped configs.
std::vector<std::string> builtin_config_names();

}  // namespace koop::rl
