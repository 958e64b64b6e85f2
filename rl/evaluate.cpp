#include "koop/rl/evaluate.hpp"

#include <cmath>

namespace koop::rl {

PolicyActor::PolicyActor(ActorCritic<float>& policy, const ObsNormalizer& norm, Index obs_dim, Index act_dim)
    : policy_(policy), norm_(norm), raw_(1, obs_dim), normed_(1, obs_dim), mean_(1, act_dim), log_std_(1, act_dim) {}

void PolicyActor::act(const Eigen::VectorXd& obs, bool deterministic, Rng& rng, Eigen::VectorXd& action) {
  raw_.row(0) = obs.transpose();
  norm_.normalize(raw_, normed_);
  policy_.distribution_batch(normed_, mean_, log_std_);
  if (!deterministic)
    for (Index j = 0; j < mean_.cols(); ++j)
      mean_(0, j) += std::exp(log_std_(0, j)) * static_cast<float>(rng.normal());
  if (policy_.def().squashed) policy_.squash_to_env(mean_);
  for (Index j = 0; j < mean_.cols(); ++j) action(j) = mean_(0, j);
}

EvalResult evaluate(envs::Env& env, ActorCritic<float>& policy, const ObsNormalizer& norm, int episodes,
                    bool deterministic, std::uint64_t seed, const std::atomic<bool>* stop) {
  const Index n = env.spec().obs_dim, m = env.spec().act_dim;
  Rng rng(seed);
  EvalResult r;
  r.seed = seed;
  PolicyActor actor(policy, norm, n, m);
  Eigen::VectorXd obs(n), action(m);
  for (int e = 0; e < episodes; ++e) {
    env.reset_into(rng.next(), obs);
    double total = 0;
    int length = 0;
    for (;;) {
      if (stop && stop->load(std::memory_order_relaxed)) {
        EvalResult stopped;
        stopped.seed = seed;
        stopped.stopped = true;
        return stopped;
      }
      actor.act(obs, deterministic, rng, action);
      const envs::StepInfo info = env.step_into(action, obs);
      total += info.reward;
      ++length;
      if (info.done()) break;
    }
    if (const std::optional<bool> success = env.success()) r.successes = r.successes.value_or(0) + (*success ? 1 : 0);
    r.returns.push_back(total);
    r.lengths.push_back(length);
  }
  if (episodes > 0) {
    double sum = 0, sq = 0, len = 0;
    for (std::size_t i = 0; i < r.returns.size(); ++i) {
      sum += r.returns[i];
      len += r.lengths[i];
    }
    r.mean_return = sum / episodes;
    for (double x : r.returns) sq += (x - r.mean_return) * (x - r.mean_return);
    r.std_return = std::sqrt(sq / episodes);
    r.mean_length = len / episodes;
  }
  return r;
}

}  // namespace koop::rl
