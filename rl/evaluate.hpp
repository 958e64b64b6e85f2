#pragma once
// Running a policy for whole episodes, deterministically (the mean action) or sampling, through the same
// real-time path a deployed policy uses, with the observation statistics frozen.

#include <vector>

#include "envs/env.hpp"
#include "rl/actor_critic.hpp"
#include "rl/normalize.hpp"

namespace koop::rl {

struct EvalResult {
  std::vector<double> returns, lengths;
  double mean_return = 0, std_return = 0, mean_length = 0;
};

/// Runs `episodes` episodes of env (episode i reset with a seed drawn from `seed`) and summarises them.
EvalResult evaluate(envs::Env& env, ActorCritic<float>& policy, const ObsNormalizer& norm, int episodes,
                    bool deterministic, std::uint64_t seed);

}  // namespace koop::rl
