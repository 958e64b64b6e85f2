// The PPO loss terms against values computed by hand, and their gradients.

#include <doctest/doctest.h>

#include <cmath>
#include <numbers>

#include "koop/rl/ppo_loss.hpp"
#include "koop/tape/gradcheck.hpp"

using namespace koop;
using namespace koop::rl;
using Md = Matrix<double>;

TEST_CASE("the clipped surrogate, clipped value loss and entropy match a hand computation") {
  Tape<double> t;
  // Ratios e^0.5 = 1.65 (clipped for a positive advantage), e^-0.5 = 0.61 (clipped for a negative one), 1.
  Md new_lp{{0.5}, {-0.5}, {0.0}}, old_lp = Md::Zero(3, 1), adv{{2.0}, {-1.0}, {3.0}};
  Md v{{1.0}, {0.0}, {2.0}}, old_v{{0.5}, {0.5}, {2.0}}, ret{{2.0}, {1.0}, {1.0}};
  Md log_std{{0.1, -0.2}};
  PpoLossTerms<double> l = ppo_loss_terms<double>(t.constant(new_lp), t.constant(old_lp), t.constant(adv), t.constant(v),
                                                  t.constant(old_v), t.constant(ret), t.constant(log_std), 0.2, true);
  const double r0 = std::exp(0.5), r1 = std::exp(-0.5);
  const double pg0 = std::max(-2.0 * r0, -2.0 * 1.2), pg1 = std::max(1.0 * r1, 1.0 * 0.8), pg2 = -3.0;
  CHECK(l.policy.item() == doctest::Approx((pg0 + pg1 + pg2) / 3));
  // Values: v - old_v = 0.5, -0.5, 0 are clipped to 0.2, -0.2, 0.
  const double v0 = std::max(1.0, std::pow(0.7 - 2.0, 2)), v1 = std::max(1.0, std::pow(0.3 - 1.0, 2)), v2 = 1.0;
  CHECK(l.value.item() == doctest::Approx(0.5 * (v0 + v1 + v2) / 3));
  const double entropy = 0.1 - 0.2 + 2 * 0.5 * (1 + std::log(2 * std::numbers::pi));
  CHECK(l.entropy.item() == doctest::Approx(entropy));

  PpoLossTerms<double> plain = ppo_loss_terms<double>(t.constant(new_lp), t.constant(old_lp), t.constant(adv),
                                                      t.constant(v), t.constant(old_v), t.constant(ret),
                                                      t.constant(log_std), 0.2, false);
  CHECK(plain.value.item() == doctest::Approx(0.5 * (1.0 + 1.0 + 1.0) / 3));
}

TEST_CASE("the PPO loss terms have correct gradients away from the clip edges") {
  Rng rng(3);
  Param<double> new_lp("logp", Md{{0.05}, {-0.4}, {0.3}, {-0.02}}), v("v", rng.normal_matrix<double>(4, 1));
  Param<double> log_std("log_std", Md{{0.2, -0.1}});
  Md adv = rng.normal_matrix<double>(4, 1), old_v = rng.normal_matrix<double>(4, 1), ret = rng.normal_matrix<double>(4, 1);
  GradcheckResult r = gradcheck({&new_lp, &v, &log_std}, [&](Tape<double>& t) {
    PpoLossTerms<double> l = ppo_loss_terms<double>(t.param(new_lp), t.constant(Md::Zero(4, 1)), t.constant(adv),
                                                    t.param(v), t.constant(old_v), t.constant(ret), t.param(log_std),
                                                    0.2, true);
    return add(add(l.policy, l.value), l.entropy);
  });
  INFO(r.worst);
  CHECK(r.pass);
}
