// Gradients through the iLQR solution (Ilqr::record): on linear dynamics they are the exact derivatives of the
// solution, checked by central differences of whole solves, with and without bounds that bind; on network
// dynamics the recorded graph is checked by gradcheck, and its value is the solver's.

#include <doctest/doctest.h>

#include "approx.hpp"
#include "ilqr_fixtures.hpp"
#include "koop/tape/gradcheck.hpp"

using namespace koop;
using namespace koop::il;
using namespace koop::il::test;

namespace {

/// A problem whose cost weights, cost vector and initial state are parameters: C = diag(exp(log_w)).
struct Problem {
  Index n, m;
  int horizon;
  nn::Mlp<double> net;
  bool residual;
  Vd lo, hi;
  int iterations = 100;
  Param<double> log_w, c, x0;

  Problem(nn::Mlp<double> network, Index n_, Index m_, int horizon_, bool residual_, Vd lo_, Vd hi_, Rng& rng)
      : n(n_), m(m_), horizon(horizon_), net(std::move(network)), residual(residual_), lo(std::move(lo_)),
        hi(std::move(hi_)), log_w("log_w", rng.uniform_matrix<double>(n_ + m_, 1, -1.0, 0.5)),
        c("c", rng.normal_matrix<double>(n_ + m_, 1, 0.5)), x0("x0", rng.normal_matrix<double>(1, n_, 1.5)) {}

  QuadCost<double> cost() const { return diagonal_cost(Vd(log_w.value.array().exp()), c.value); }

  IlqrDef def() const {
    IlqrDef d;
    d.horizon = horizon;
    d.iterations = iterations;
    d.tolerance = 1e-13;
    return d;
  }

  /// The solution for the current parameter values.
  IlqrSolution<double> solve() {
    NnDynamics<double> f(net, n, m, residual);
    Ilqr<double> solver(f, cost(), lo, hi, def());
    return solver.solve(x0.value.row(0).transpose());
  }

  /// <seed, u_0> through the recorded LQR; fills the parameters' gradients. Returns the recording.
  IlqrTape<double> backward(const Md& seed, bool step_value = false) {
    NnDynamics<double> f(net, n, m, residual);
    Ilqr<double> solver(f, cost(), lo, hi, def());
    const IlqrSolution<double> sol = solver.solve(x0.value.row(0).transpose());
    Tape<double> t;
    IlqrTape<double> out = solver.record(t, sol, t.param(x0), diag(exp(t.param(log_w))), t.param(c), step_value);
    t.backward(sum(slice(out.u, 0, 0, 1, m) * t.constant(seed)));
    last_value = out.u.value();
    return out;
  }

  std::vector<Param<double>*> params() {
    std::vector<Param<double>*> p{&log_w, &c, &x0};
    net.collect(p);
    return p;
  }
  Md last_value;
};

/// Central differences of <seed, u_0(solve)> against the recorded gradient for every element of `params` (all of
/// the problem's when empty): the largest |analytic - numeric| / (1 + |numeric|).
double worst_against_solves(Problem& p, const Md& seed, std::vector<Param<double>*> params = {}, double step = 1e-6) {
  for (Param<double>* q : p.params()) q->zero_grad();
  p.backward(seed);
  if (params.empty()) params = p.params();
  double worst = 0;
  for (Param<double>* q : params) {
    for (Index i = 0; i < q->value.size(); ++i) {
      const double x = q->value(i), h = step * std::max(1.0, std::abs(x));
      q->value(i) = x + h;
      const double up = (seed.array() * p.solve().u.row(0).array()).sum();
      q->value(i) = x - h;
      const double down = (seed.array() * p.solve().u.row(0).array()).sum();
      q->value(i) = x;
      const double numeric = (up - down) / (2 * h), analytic = q->grad(i);
      worst = std::max(worst, std::abs(analytic - numeric) / (1 + std::abs(numeric)));
    }
  }
  return worst;
}

void check_against_solves(Problem& p, const Md& seed, double tol) {
  const double worst = worst_against_solves(p, seed);
  CHECK(worst <= tol);
}

}  // namespace

TEST_CASE("ilqr gradients: linear dynamics, no bound binding: d u_0 matches differences of whole solves") {
  Rng rng(12);
  Md a, b;
  random_linear(rng, 3, 2, a, b);
  Problem p(linear_net(a, b), 3, 2, 6, false, bound(2, -1e6), bound(2, 1e6), rng);
  const IlqrSolution<double> sol = p.solve();
  REQUIRE(sol.converged_at > 0);
  const Md seed{{0.7, -1.3}};
  check_against_solves(p, seed, 1e-6);
  // The value is the solver's.
  CHECK_MAT_NEAR(p.last_value, sol.u, 1e-14);
}

TEST_CASE("ilqr gradients: linear dynamics with binding bounds: clamped controls get no gradient, free ones the "
          "derivative of the constrained optimum") {
  Rng rng(31);
  Md a, b;
  random_linear(rng, 3, 2, a, b);
  Problem p(linear_net(a, b), 3, 2, 8, false, Vd{{-0.4, -0.3}}, Vd{{0.4, 0.3}}, rng);
  p.x0.value = Md{{2.5, -2.0, 1.5}};
  const IlqrSolution<double> sol = p.solve();
  REQUIRE(sol.converged_at > 0);
  // Some controls bind, and not all: the active set is mixed.
  const IlqrTape<double> taped = p.backward(Md{{1.0, 0.0}});
  CHECK(taped.free_controls > 0);
  CHECK(taped.free_controls < 8 * 2);
  check_against_solves(p, Md{{0.6, 1.1}}, 1e-5);
  check_against_solves(p, Md{{1.0, 0.0}}, 1e-5);
  check_against_solves(p, Md{{0.0, 1.0}}, 1e-5);
}

TEST_CASE("ilqr gradients: on network dynamics the recorded LQR passes gradcheck, and keeps the solver's value") {
  Rng rng(5);
  for (bool residual : {false, true}) {
    CAPTURE(residual);
    Problem p(tanh_net(3, 1, 16, 9), 3, 1, 5, residual, bound(1, -0.5), bound(1, 0.5), rng);
    p.iterations = 40;
    const IlqrSolution<double> sol = p.solve();
    NnDynamics<double> f(p.net, 3, 1, residual);
    Ilqr<double> solver(f, p.cost(), p.lo, p.hi, p.def());
    const GradcheckResult r = gradcheck(p.params(), [&](Tape<double>& t) {
      return solver.record(t, sol, t.param(p.x0), diag(exp(t.param(p.log_w))), t.param(p.c), true).u;
    });
    INFO(r.worst);
    CHECK(r.pass);
    Tape<double> t;
    const IlqrTape<double> out = solver.record(t, sol, t.constant(p.x0.value), diag(exp(t.constant(p.log_w.value))),
                                               t.constant(p.c.value));
    CHECK_MAT_NEAR(Md(out.u.value()), sol.u, 0);
    CHECK_MAT_NEAR(Md(out.x.value()), sol.x, 0);
  }
}

TEST_CASE("ilqr gradients: on network dynamics they leave out f's second derivatives, as mpc.pytorch's do: the gap "
          "to differences of whole solves shrinks with f's curvature") {
  double gap[2];
  for (int i = 0; i < 2; ++i) {
    Rng rng(31);
    nn::Mlp<double> net = tanh_net(3, 2, 32, 4);
    if (i == 1) net.layers.back().weight.value *= 0.01;  // nearly the identity: x' = x + (almost constant)
    Problem p(std::move(net), 3, 2, 8, true, Vd{{-0.4, -0.3}}, Vd{{0.4, 0.3}}, rng);
    p.x0.value = Md{{2.5, -2.0, 1.5}};
    p.iterations = 400;
    const IlqrSolution<double> sol = p.solve();
    CAPTURE(sol.accepted);
    CHECK((sol.converged_at > 0 || sol.stalled_at > 0));
    gap[i] = worst_against_solves(p, Md{{0.6, 1.1}}, {&p.log_w, &p.c, &p.x0, &p.net.layers.back().bias}, 1e-4);
  }
  CAPTURE(gap[0]);
  CAPTURE(gap[1]);
  CHECK(gap[0] < 0.5);
  CHECK(gap[1] < 0.02);
  CHECK(gap[1] < 0.1 * gap[0]);
}

TEST_CASE("ilqr gradients: record checks that the tape's values are the solver's") {
  Rng rng(2);
  Problem p(tanh_net(3, 1, 8, 3), 3, 1, 4, true, bound(1, -1), bound(1, 1), rng);
  const IlqrSolution<double> sol = p.solve();
  NnDynamics<double> f(p.net, 3, 1, true);
  Ilqr<double> solver(f, p.cost(), p.lo, p.hi, p.def());
  Tape<double> t;
  const Var<double> cc = diag(exp(t.constant(p.log_w.value))), cv = t.constant(p.c.value);
  CHECK_THROWS_WITH_AS(solver.record(t, sol, t.constant(Md::Zero(1, 3)), cc, cv),
                       doctest::Contains("Ilqr::record: x0 differs"), Error);
  CHECK_THROWS_WITH_AS(solver.record(t, sol, t.constant(p.x0.value), cc, t.constant(Md::Zero(4, 1))),
                       doctest::Contains("Ilqr::record: cost_vec differs"), Error);
  CHECK_THROWS_WITH_AS(solver.record(t, sol, t.constant(Md::Zero(3, 1)), cc, cv),
                       doctest::Contains("Ilqr::record: x0 must be 1 x n"), Error);
}
