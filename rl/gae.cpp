#include "koop/rl/gae.hpp"

namespace koop::rl {

GaeOutput gae(const GaeInput& in, double gamma, double lambda, bool bootstrap_truncation) {
  const Eigen::Index steps = in.rewards.rows(), envs = in.rewards.cols();
  GaeOutput out{Eigen::MatrixXd(steps, envs), Eigen::MatrixXd(steps, envs)};
  for (Eigen::Index e = 0; e < envs; ++e) {
    double next_advantage = 0;
    for (Eigen::Index t = steps - 1; t >= 0; --t) {
      const bool terminated = in.terminated(t, e) != 0, truncated = in.truncated(t, e) != 0;
      double next_value = t + 1 < steps ? in.values(t + 1, e) : in.last_values(e);
      if (terminated) next_value = 0;
      else if (truncated) next_value = bootstrap_truncation ? in.truncated_values(t, e) : 0;
      const bool continues = !terminated && !truncated;
      const double delta = in.rewards(t, e) + gamma * next_value - in.values(t, e);
      next_advantage = delta + (continues ? gamma * lambda * next_advantage : 0.0);
      out.advantages(t, e) = next_advantage;
    }
  }
  out.returns = out.advantages + in.values;
  return out;
}

}  // namespace koop::rl
