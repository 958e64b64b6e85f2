// GAE against values computed by hand, including termination and time-limit truncation.

#include <doctest/doctest.h>

#include "approx.hpp"
#include "koop/rl/gae.hpp"

using namespace koop::rl;
using Eigen::MatrixXd;

namespace {
GaeInput two_envs() {
  GaeInput in;
  in.rewards = MatrixXd{{1.0, 0.5}, {2.0, -1.0}, {3.0, 0.0}};
  in.values = MatrixXd{{0.5, 0.2}, {1.0, 0.1}, {1.5, -0.3}};
  in.terminated = MatrixXd::Zero(3, 2);
  in.truncated = MatrixXd::Zero(3, 2);
  in.truncated_values = MatrixXd::Zero(3, 2);
  in.last_values = Eigen::VectorXd{{2.0, 0.4}};
  return in;
}
}  // namespace

TEST_CASE("GAE without episode ends is the discounted sum of TD errors") {
  const double g = 0.9, l = 0.8;
  GaeOutput out = gae(two_envs(), g, l);
  // env 0: deltas 1 + .9*1 - .5 = 1.4, 2 + .9*1.5 - 1 = 2.35, 3 + .9*2 - 1.5 = 3.3
  const double a2 = 3.3, a1 = 2.35 + g * l * a2, a0 = 1.4 + g * l * a1;
  CHECK(out.advantages(2, 0) == doctest::Approx(a2));
  CHECK(out.advantages(1, 0) == doctest::Approx(a1));
  CHECK(out.advantages(0, 0) == doctest::Approx(a0));
  CHECK(out.returns(0, 0) == doctest::Approx(a0 + 0.5));
}

TEST_CASE("termination cuts the chain and bootstraps nothing; truncation bootstraps from the final observation") {
  const double g = 0.9, l = 0.8;
  GaeInput in = two_envs();
  in.terminated(1, 0) = 1;  // env 0's episode ends at step 1 by the task
  in.truncated(0, 1) = 1;   // env 1's episode hits the time limit at step 0
  in.truncated_values(0, 1) = 5.0;
  GaeOutput out = gae(in, g, l);
  const double a2 = 3.3;               // a new episode: unaffected
  const double a1 = 2.0 - 1.0;         // r - V, no bootstrap, no chain
  const double a0 = 1.4 + g * l * a1;  // step 0 continues into step 1
  CHECK(out.advantages(2, 0) == doctest::Approx(a2));
  CHECK(out.advantages(1, 0) == doctest::Approx(a1));
  CHECK(out.advantages(0, 0) == doctest::Approx(a0));
  CHECK(out.advantages(0, 1) == doctest::Approx(0.5 + g * 5.0 - 0.2));  // bootstrapped, chain cut

  GaeOutput no_bootstrap = gae(in, g, l, /*bootstrap_truncation=*/false);
  CHECK(no_bootstrap.advantages(0, 1) == doctest::Approx(0.5 - 0.2));
  CHECK(no_bootstrap.advantages(1, 0) == doctest::Approx(a1));
}
