#include <doctest/doctest.h>

#include <algorithm>

#include "approx.hpp"
#include "koop/rl/normalize.hpp"
#include "koop/core/rng.hpp"

using namespace koop;
using namespace koop::rl;

TEST_CASE("running statistics merged batch by batch equal those of all the data at once") {
  Rng rng(1);
  Eigen::MatrixXd all = rng.normal_matrix<double>(300, 3) * 2.0;
  all.col(1).array() += 5.0;
  RunningMeanStd rms(3);
  rms.update(all.topRows(100));
  rms.update(all.middleRows(100, 150));
  for (Eigen::Index i = 250; i < 300; ++i) rms.update_one(all.row(i).transpose());
  const Eigen::VectorXd mean = all.colwise().mean().transpose();
  const Eigen::VectorXd var = (all.rowwise() - mean.transpose()).array().square().colwise().mean().transpose();
  CHECK_MAT_NEAR(rms.mean(), mean, 1e-5);
  CHECK_MAT_NEAR(rms.var(), var, 1e-4);
}

TEST_CASE("observation normalisation standardises and clips, and round-trips through an archive") {
  ObsNormalizer norm(2, 3.0, true);
  Eigen::MatrixXd batch{{0.0, 10.0}, {2.0, 30.0}};
  norm.update(batch);
  Eigen::MatrixXf out(2, 2);
  norm.normalize(Eigen::MatrixXd{{1.0, 20.0}, {100.0, -100.0}}, out);
  CHECK(out(0, 0) == doctest::Approx(0.0).epsilon(1e-3));
  CHECK(out(0, 1) == doctest::Approx(0.0).epsilon(1e-3));
  CHECK(out(1, 0) == doctest::Approx(3.0));
  CHECK(out(1, 1) == doctest::Approx(-3.0));
  nn::Archive a;
  norm.save(a, "n/");
  ObsNormalizer copy(2, 3.0, true);
  copy.load(a, "n/");
  CHECK(copy.stats().mean() == norm.stats().mean());
  ObsNormalizer wrong(3, 3.0, true);
  CHECK_THROWS_AS(wrong.load(a, "n/"), Error);
  ObsNormalizer off(2, 3.0, false);
  off.normalize(batch, out);
  CHECK(out(1, 1) == 30.0f);
}

TEST_CASE("reward scaling divides by the std of the discounted return and clips") {
  RewardScaler scaler(1, 0.5, 10.0, true);
  Eigen::Array<bool, Eigen::Dynamic, 1> not_done = Eigen::Array<bool, Eigen::Dynamic, 1>::Constant(1, false);
  Eigen::VectorXd r(1);
  std::vector<double> returns;
  double g = 0;
  RunningMeanStd reference(1);
  for (int i = 0; i < 50; ++i) {
    const double raw = (i % 3) - 1.0;
    g = 0.5 * g + raw;
    reference.update_one(Eigen::VectorXd::Constant(1, g));
    r(0) = raw;
    scaler.scale(r, not_done);
    const double expected = std::clamp(raw / std::sqrt(reference.var()(0) + 1e-8), -10.0, 10.0);
    CHECK(r(0) == doctest::Approx(expected));
  }
}
