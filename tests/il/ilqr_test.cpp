// The box-constrained iLQR: the Riccati answer on linear dynamics in one iteration, bounds, a cost that never
// rises, the fixed iteration count, and the argument checks.

#include <doctest/doctest.h>

#include "approx.hpp"
#include "ilqr_fixtures.hpp"
#include "koop/koopman/riccati.hpp"

using namespace koop;
using namespace koop::il;
using namespace koop::il::test;

namespace {

/// The first control of the (horizon)-step LQR min Σ |x_t - g|_Q^2 + |u_t|_R^2 + |x_T - g|_Q^2 from koopman's
/// Riccati recursion: u = -K0 x + k0.
Vd riccati_control(const Md& a, const Md& b, const Md& q, const Md& r, const Vd& g, const Vd& x, int horizon) {
  Tape<double> t;
  koopman::RiccatiTerms<double> lqr = koopman::riccati<double>(t.constant(a), t.constant(b), t.constant(q),
                                                               t.constant(r), t.constant(Md(q * g)), horizon);
  return -lqr.K0().value() * x + lqr.k0().value();
}

IlqrDef def_with(int horizon, int iterations) {
  IlqrDef d;
  d.horizon = horizon;
  d.iterations = iterations;
  return d;
}

}  // namespace

TEST_CASE("ilqr: on linear dynamics with no bound binding, one iteration gives koopman's Riccati solution") {
  Rng rng(4);
  for (int horizon : {1, 3, 8}) {
    CAPTURE(horizon);
    const Index n = 4, m = 2;
    Md a, b;
    random_linear(rng, n, m, a, b);
    const Md q = rng.uniform_matrix<double>(n, 1, 0.5, 2.0).asDiagonal();
    const Md r = rng.uniform_matrix<double>(m, 1, 0.1, 1.0).asDiagonal();
    const Vd g = rng.normal_matrix<double>(n, 1), x0 = rng.normal_matrix<double>(n, 1);
    // (x - g)ᵀQ(x - g) + uᵀRu = ½ τᵀ C τ + cᵀ τ + const with C = 2 diag(Q, R), c = (-2 Q g, 0).
    QuadCost<double> cost{Md::Zero(n + m, n + m), Md::Zero(n + m, 1)};
    cost.C.topLeftCorner(n, n) = 2 * q;
    cost.C.bottomRightCorner(m, m) = 2 * r;
    cost.c.topRows(n) = -2 * q * g;
    nn::Mlp<double> net = linear_net(a, b);
    NnDynamics<double> f(net, n, m, false);
    Ilqr<double> solver(f, cost, bound(m, -INFINITY), bound(m, INFINITY), def_with(horizon, 3));
    const IlqrSolution<double> sol = solver.solve(x0);
    // Each u_t is the first control of the (T - t)-step problem from x_t.
    for (int t = 0; t < horizon; ++t) {
      const Vd x_t = sol.x.row(t).transpose();
      CHECK_MAT_NEAR(Vd(sol.u.row(t).transpose()), riccati_control(a, b, q, r, g, x_t, horizon - t), 1e-9);
    }
    CHECK(sol.accepted == 1);
    CHECK(sol.converged_at == 2);  // the second linearisation finds nothing left to do
    REQUIRE(sol.costs.size() == 4);
    CHECK(sol.costs[1] < sol.costs[0]);
    CHECK(sol.costs[3] == doctest::Approx(sol.costs[1]).epsilon(1e-14));
    CHECK(solver.total_cost(sol.x, sol.u) == doctest::Approx(sol.costs.back()));
  }
}

TEST_CASE("ilqr: the controls stay within their bounds, and bounds that bind are met exactly") {
  Rng rng(8);
  nn::Mlp<double> net = tanh_net(3, 2, 32, 21);
  NnDynamics<double> f(net, 3, 2, true);
  QuadCost<double> cost = diagonal_cost(Vd{{1, 1, 0.5, 0.01, 0.01}}, Vd{{-1, 0, 0, 0, 0}});
  const Vd lo{{-0.2, -1.0}}, hi{{0.5, 0.1}};
  Ilqr<double> solver(f, cost, lo, hi, def_with(12, 40));
  int at_bound = 0;
  for (int trial = 0; trial < 5; ++trial) {
    const Vd x0 = rng.normal_matrix<double>(3, 1, 2.0);
    const IlqrSolution<double> sol = solver.solve(x0);
    for (Index t = 0; t < sol.u.rows(); ++t)
      for (Index j = 0; j < 2; ++j) {
        CHECK(sol.u(t, j) >= lo[j]);
        CHECK(sol.u(t, j) <= hi[j]);
        if (sol.u(t, j) == lo[j] || sol.u(t, j) == hi[j]) ++at_bound;
      }
  }
  CHECK(at_bound > 10);
}

TEST_CASE("ilqr: with the line search the total cost never rises over the iterations") {
  for (std::uint64_t seed : {1, 2, 3, 4}) {
    CAPTURE(seed);
    nn::Mlp<double> net = tanh_net(3, 1, 64, seed);
    NnDynamics<double> f(net, 3, 1, true);
    Ilqr<double> solver(f, pendulum_cost(), bound(1, -2), bound(1, 2), def_with(20, 32));
    Rng rng(seed + 10);
    const double theta = rng.uniform(-3.0, 3.0);
    const Vd x0{{std::cos(theta), std::sin(theta), rng.uniform(-1.0, 1.0)}};
    const IlqrSolution<double> sol = solver.solve(x0);
    REQUIRE(sol.costs.size() == 33);
    CHECK(sol.iterations == 32);
    for (std::size_t i = 1; i < sol.costs.size(); ++i) CHECK(sol.costs[i] <= sol.costs[i - 1]);
    CHECK(sol.costs.back() < sol.costs.front());
    CHECK(sol.accepted >= 1);
    CHECK(solver.total_cost(sol.x, sol.u) == doctest::Approx(sol.costs.back()).epsilon(1e-12));
  }
}

TEST_CASE("ilqr: on network dynamics the solution meets the first-order conditions of the box-constrained problem") {
  // dJ/du_t by central differences of whole rollouts: zero where u_t is inside the box, pointing out of it where
  // u_t sits on a bound.
  nn::Mlp<double> net = tanh_net(3, 2, 16, 6);
  NnDynamics<double> f(net, 3, 2, true);
  const Vd lo{{-0.5, -0.3}}, hi{{0.5, 0.3}};
  IlqrDef d = def_with(6, 300);
  d.tolerance = 1e-10;
  Ilqr<double> solver(f, diagonal_cost(Vd{{1, 1, 0.5, 0.05, 0.1}}, Vd{{-1, 0.3, 0, 0, 0}}), lo, hi, d);
  const Vd x0{{2.0, -1.0, 1.0}};
  const IlqrSolution<double> sol = solver.solve(x0);
  CHECK((sol.converged_at > 0 || sol.stalled_at > 0));
  auto cost_of = [&](const Md& u) {
    Md x(7, 3);
    x.row(0) = x0.transpose();
    Vd next(3);
    for (Index t = 0; t < 6; ++t) {
      f.step(x.row(t).transpose(), u.row(t).transpose(), next);
      x.row(t + 1) = next.transpose();
    }
    return solver.total_cost(x, u);
  };
  int inside = 0, on_bound = 0;
  for (Index t = 0; t < 6; ++t)
    for (Index j = 0; j < 2; ++j) {
      Md up = sol.u, down = sol.u;
      up(t, j) += 1e-6;
      down(t, j) -= 1e-6;
      const double g = (cost_of(up) - cost_of(down)) / 2e-6;
      CAPTURE(t);
      CAPTURE(j);
      if (sol.u(t, j) <= lo[j]) {
        ++on_bound;
        CHECK(g >= -1e-6);
      } else if (sol.u(t, j) >= hi[j]) {
        ++on_bound;
        CHECK(g <= 1e-6);
      } else {
        ++inside;
        CHECK(std::abs(g) <= 1e-5);
      }
    }
  CHECK(inside > 0);
  CHECK(on_bound > 0);
}

TEST_CASE("ilqr: a fixed iteration count, or a stop at the first converged iteration") {
  Md a, b;
  Rng rng(3);
  random_linear(rng, 3, 1, a, b);
  nn::Mlp<double> net = linear_net(a, b);
  NnDynamics<double> f(net, 3, 1, false);
  IlqrDef d = def_with(5, 10);
  const Vd x0 = rng.normal_matrix<double>(3, 1);
  Ilqr<double> all(f, pendulum_cost(), bound(1, -1e9), bound(1, 1e9), d);
  CHECK(all.solve(x0).iterations == 10);
  d.stop_when_converged = true;
  Ilqr<double> early(f, pendulum_cost(), bound(1, -1e9), bound(1, 1e9), d);
  const IlqrSolution<double> sol = early.solve(x0);
  CHECK(sol.iterations == 2);
  CHECK(sol.converged_at == 2);
  // A warm start at the solution converges at once.
  const IlqrSolution<double> again = early.solve(x0, &sol.u);
  CHECK(again.converged_at == 1);
  CHECK(again.rollouts == 0);
}

TEST_CASE("ilqr: arguments are checked, naming the function and the argument") {
  nn::Mlp<double> net = tanh_net(3, 1, 8, 1);
  NnDynamics<double> f(net, 3, 1, true);
  const Vd lo = bound(1, -2), hi = bound(1, 2);
  CHECK_THROWS_WITH_AS(Ilqr<double>(f, pendulum_cost(), lo, hi, def_with(0, 3)),
                       doctest::Contains("Ilqr: def.horizon must be positive"), Error);
  CHECK_THROWS_WITH_AS(Ilqr<double>(f, pendulum_cost(), lo, hi, def_with(5, 0)),
                       doctest::Contains("Ilqr: def.iterations"), Error);
  IlqrDef bad = def_with(5, 3);
  bad.line_search_decay = 1;
  CHECK_THROWS_WITH_AS(Ilqr<double>(f, pendulum_cost(), lo, hi, bad), doctest::Contains("line_search_decay"), Error);
  CHECK_THROWS_WITH_AS(Ilqr<double>(f, diagonal_cost(Vd{{1, 1, 1}}, Vd::Zero(3)), lo, hi, def_with(5, 3)),
                       doctest::Contains("Ilqr: cost.C must be (n + m) x (n + m) = 4 x 4"), Error);
  CHECK_THROWS_WITH_AS(Ilqr<double>(f, diagonal_cost(Vd{{1, 1, 1, 0}}, Vd::Zero(4)), lo, hi, def_with(5, 3)),
                       doctest::Contains("C_uu must be positive definite"), Error);
  QuadCost<double> asym = pendulum_cost();
  asym.C(0, 1) = 0.5;
  CHECK_THROWS_WITH_AS(Ilqr<double>(f, asym, lo, hi, def_with(5, 3)), doctest::Contains("symmetric"), Error);
  CHECK_THROWS_WITH_AS(Ilqr<double>(f, pendulum_cost(), hi, lo, def_with(5, 3)), doctest::Contains("Ilqr: lo[0]"),
                       Error);
  Ilqr<double> solver(f, pendulum_cost(), lo, hi, def_with(5, 3));
  CHECK_THROWS_WITH_AS(solver.solve(Vd::Zero(2)), doctest::Contains("Ilqr::solve: x0 must have n = 3"), Error);
  const Md u_bad = Md::Zero(4, 1);
  CHECK_THROWS_WITH_AS(solver.solve(Vd::Zero(3), &u_bad), doctest::Contains("Ilqr::solve: u_init must be T x m"),
                       Error);
}
