#include "rl/evaluate.hpp"

#include <cmath>

namespace koop::rl {

EvalResult evaluate(envs::Env& env, ActorCritic<float>& policy, const ObsNormalizer& norm, int episodes,
                    bool deterministic, std::uint64_t seed) {
  const Index n = env.spec().obs_dim, m = env.spec().act_dim;
  Rng rng(seed);
  EvalResult r;
  Eigen::MatrixXd raw(1, n);
  Eigen::MatrixXf obs(1, n), mean(1, m);
  Eigen::VectorXd obs_vec(n), action(m);
  const Matrix<float> std_dev = policy.std_dev();
  for (int e = 0; e < episodes; ++e) {
    env.reset_into(rng.next(), obs_vec);
    double total = 0;
    int length = 0;
    for (;;) {
      raw.row(0) = obs_vec.transpose();
      norm.normalize(raw, obs);
      policy.mean_batch(obs, mean);
      for (Index j = 0; j < m; ++j)
        action(j) = mean(0, j) + (deterministic ? 0.0 : static_cast<double>(std_dev(0, j)) * rng.normal());
      const envs::StepInfo info = env.step_into(action, obs_vec);
      total += info.reward;
      ++length;
      if (info.done()) break;
    }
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
