#pragma once
// Running a policy for whole episodes, deterministically (the mean action) or sampling, through the same
// real-time path a deployed policy uses, with the observation statistics frozen.

#include <atomic>
#include <cstdint>
#include <optional>
#include <vector>

#include "koop/envs/env.hpp"
#include "koop/rl/actor_critic.hpp"
#include "koop/rl/normalize.hpp"

namespace koop::rl {

/// A trained policy acting on raw observations one at a time, as koop eval and koop render run it: the
/// observation normalised with the frozen statistics, the mean action, plus Gaussian noise of the policy's std
/// unless deterministic; a squashed (SAC) policy's action is then tanh'd onto the env's bounds (deterministic:
/// tanh of the mean). Its buffers are made once, so act() allocates nothing.
class PolicyActor {
 public:
  PolicyActor(ActorCritic<float>& policy, const ObsNormalizer& norm, Index obs_dim, Index act_dim);
  /// Writes the action for `obs` into `action` (size act_dim); draws act_dim normals from rng unless deterministic.
  void act(const Eigen::VectorXd& obs, bool deterministic, Rng& rng, Eigen::VectorXd& action);

 private:
  ActorCritic<float>& policy_;
  const ObsNormalizer& norm_;
  Eigen::MatrixXd raw_;
  Eigen::MatrixXf normed_, mean_, log_std_;
};

struct EvalResult {
  std::vector<double> returns, lengths;
  double mean_return = 0, std_return = 0, mean_length = 0;
  /// Episodes that ended meeting the env's success criterion (Env::success()); nullopt for envs without one.
  std::optional<int> successes;
  /// The seed the episodes were drawn from: `koop eval --seed` with it replays them.
  std::uint64_t seed = 0;
  /// True when `stop` ended the evaluation part way: the numbers above are then empty.
  bool stopped = false;
};

/// Runs `episodes` episodes of env (episode i reset with a seed drawn from `seed`) and summarises them; a `stop`
/// that becomes true ends it within a step, with nothing summarised.
EvalResult evaluate(envs::Env& env, ActorCritic<float>& policy, const ObsNormalizer& norm, int episodes,
                    bool deterministic, std::uint64_t seed, const std::atomic<bool>* stop = nullptr);

}  // namespace koop::rl
