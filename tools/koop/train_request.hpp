#pragma once
// What `koop train` is asked to start, and the configuration it makes of it: shared with `koop sweep`, which checks
// every run of its grid this way before it writes or starts anything.

#include <cstdint>
#include <string>
#include <vector>

#include "koop/rl/config.hpp"

namespace koop::cli {

/// The flags of `koop train` that make a new run's configuration (-1 or "": not given).
struct TrainRequest {
  std::string env, policy, algo, config;
  std::vector<std::string> sets;
  std::int64_t steps = -1;
  std::int64_t seed = -1;
  int envs = -1, threads = -1;
};

/// The configuration `koop train` builds from `request`: the env's defaults, the --config file, the flags and the
/// --set overrides, checked (env, policy, keys, ranges, env options); throws koop::Error with one line.
rl::TrainConfig train_config(const TrainRequest& request);

}  // namespace koop::cli
