// Value iteration: fixed points known in closed form, convergence to the stated tolerance, and the greedy expert
// swinging the mpc.pytorch pendulum up and holding it from several starts.

#include <doctest/doctest.h>

#include <cmath>
#include <numbers>

#include "koop/core/error.hpp"
#include "koop/il/value_iteration.hpp"

using namespace koop;
using namespace koop::il;

namespace {

constexpr double kPi = std::numbers::pi;

ValueIterationDef small_grid() {
  ValueIterationDef d;
  d.angle_points = 64;
  d.speed_points = 33;
  d.torque_levels = 5;
  return d;
}

}  // namespace

TEST_CASE("a constant cost gives V = c / (1 - gamma) everywhere") {
  GridTask task;
  task.step = [](double& th, double& thd, double u) {
    th += 0.3 * thd + u;
    thd = 0.5 * thd;
  };
  task.cost = [](double, double, double) { return 2.0; };
  const ValueFunction v(task, small_grid());
  CHECK(v.grid().minCoeff() == doctest::Approx(200.0).epsilon(1e-5));
  CHECK(v.grid().maxCoeff() == doctest::Approx(200.0).epsilon(1e-5));
  CHECK(v.value(0.123, -3.3) == doctest::Approx(200.0).epsilon(1e-5));
}

TEST_CASE("standing still: V = min_u c / (1 - gamma) on the grid, the cheapest torque is chosen") {
  GridTask task;
  task.step = [](double&, double&, double) {};
  task.cost = [](double th, double thd, double u) { return th * th + 0.1 * thd * thd + (u - 1) * (u - 1); };
  const ValueFunction v(task, small_grid());  // torques -2, -1, 0, 1, 2: u = 1 costs nothing
  for (int i : {0, 10, 40}) {
    for (int j : {0, 16, 30}) {
      const double th = v.grid_angle(i), thd = v.grid_speed(j);
      CHECK(v.grid()(i, j) == doctest::Approx((th * th + 0.1 * thd * thd) / 0.01).epsilon(1e-6));
      CHECK(v.action(th, thd) == 1.0);
    }
  }
}

TEST_CASE("value iteration converges to its tolerance, and the fixed point satisfies Bellman's equation") {
  ValueIterationDef d;
  d.angle_points = 100;
  d.speed_points = 101;
  d.torque_levels = 11;
  const ValueFunction v(pendulum_task(envs::mpc_pendulum_def()), d);
  CHECK(v.last_change() < d.tolerance);
  CHECK(v.sweeps() > 10);
  // The Bellman residual at grid points is the last sweep's change at most (Gauss-Seidel reads newer values,
  // so allow the contraction's factor 1 / (1 - gamma)).
  const GridTask task = pendulum_task(envs::mpc_pendulum_def());
  double worst = 0;
  for (int i = 0; i < d.angle_points; i += 7)
    for (int j = 0; j < d.speed_points; j += 7) {
      double best = INFINITY;
      for (int a = 0; a < d.torque_levels; ++a) {
        const double u = -2 + 0.4 * a;
        double th = v.grid_angle(i), thd = v.grid_speed(j);
        const double c = task.cost(th, thd, u);
        task.step(th, thd, u);
        best = std::min(best, c + d.gamma * v.value(th, thd));
      }
      worst = std::max(worst, std::abs(best - v.grid()(i, j)));
    }
  CHECK(worst < d.tolerance / (1 - d.gamma));
  // Upright at rest is the cheapest state, hanging down the dearest at rest.
  CHECK(v.value(0, 0) < 1e-6);
  CHECK(v.value(kPi - 1e-9, 0) > v.value(1.0, 0));
  CHECK(v.value(-1.0, 0) == doctest::Approx(v.value(1.0, 0)).epsilon(1e-6));  // the task is symmetric
}

TEST_CASE("the greedy expert swings up from hanging and holds upright from several starts") {
  ValueIterationDef d;
  d.angle_points = 100;
  d.speed_points = 101;
  d.torque_levels = 11;
  const envs::PendulumDef pd = envs::mpc_pendulum_def();
  const ValueFunction v(pendulum_task(pd), d);
  for (const auto& [th0, thd0] : {std::pair{kPi, 0.0}, std::pair{-3.0, 0.5}, std::pair{2.0, -1.0},
                                  std::pair{0.3, 0.0}, std::pair{-1.0, 1.0}}) {
    CAPTURE(th0);
    CAPTURE(thd0);
    double th = th0, thd = thd0;
    for (int t = 0; t < 100; ++t) envs::pendulum_step(pd, th, thd, v.action(th, thd));
    CHECK(std::abs(envs::wrap_angle(th)) < 0.1);
    CHECK(std::abs(thd) < 0.5);
  }
}

TEST_CASE("bad settings are named") {
  ValueIterationDef d = small_grid();
  d.gamma = 1;
  CHECK_THROWS_WITH_AS(ValueFunction(pendulum_task(envs::mpc_pendulum_def()), d),
                       doctest::Contains("gamma must be in (0, 1)"), Error);
  d = small_grid();
  d.max_sweeps = 2;
  CHECK_THROWS_WITH_AS(ValueFunction(pendulum_task(envs::mpc_pendulum_def()), d), doctest::Contains("no convergence"),
                       Error);
}
