// The guarded solve: both branches, the lambda it records, backward of the evaluated function, clipping, counters.

#include <doctest/doctest.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

#include "approx.hpp"
#include "koop/tape/gradcheck.hpp"
#include "koop/tape/ops.hpp"
#include "koop/core/rng.hpp"

using namespace koop;
using Md = Matrix<double>;

namespace {

/// A symmetric matrix with the given eigenvalues and random eigenvectors.
Md with_eigenvalues(Rng& rng, std::vector<double> ev) {
  const auto n = static_cast<Index>(ev.size());
  return symmetric_input(std::move(ev)).draw(rng, n, n);
}

}  // namespace

TEST_CASE("a well-conditioned SPD matrix solves exactly like a plain Cholesky solve, with no guard event") {
  Rng rng(1);
  Md m = with_eigenvalues(rng, {4.0, 2.0, 1.0, 0.5}), y = rng.normal_matrix<double>(4, 3);
  Tape<double> t;
  Var<double> x = solve_spd(t.constant(m), t.constant(y));
  CHECK_MAT_NEAR(x.value(), Md(m.llt().solve(y)), 1e-12);
  CHECK(t.guard_stats().solves == 1);
  CHECK(t.guard_stats().events() == 0);
  CHECK(x.guard_lambda() == 0);
}

TEST_CASE("singular, indefinite and badly conditioned matrices give a finite, regularised result") {
  // 4 x 4 through Eigen's factorisation, 2 x 2 through the small-system loops (the Riccati recursion's m x m).
  Rng rng(2);
  struct Input {
    const char* what;
    Md m;
  };
  Md rank2 = rng.normal_matrix<double>(4, 2), rank1 = rng.normal_matrix<double>(2, 1);
  const std::vector<Input> inputs = {
      {"singular", rank2 * rank2.transpose()},
      {"indefinite", with_eigenvalues(rng, {3.0, 1.0, -0.5, -2.0})},
      {"badly conditioned", with_eigenvalues(rng, {1.0, 0.5, 0.1, 1e-15})},
      {"zero", Md::Zero(4, 4)},
      {"singular 2x2", rank1 * rank1.transpose()},
      {"indefinite 2x2", with_eigenvalues(rng, {1.0, -0.5})},
      {"badly conditioned 2x2", with_eigenvalues(rng, {1.0, 1e-15})},
      {"zero 2x2", Md::Zero(2, 2)},
  };
  for (const Input& in : inputs) {
    CAPTURE(in.what);
    const Index n = in.m.rows();
    const Md y = rng.normal_matrix<double>(n, 2);
    Tape<double> t;
    Var<double> x = solve_spd(t.constant(in.m), t.constant(y));
    CHECK(x.value().allFinite());
    const double lambda = x.guard_lambda();
    CHECK(lambda > 0);
    CHECK(t.guard_stats().regularized == 1);
    CHECK(t.guard_stats().last_lambda == lambda);
    CHECK(t.to_string().find("lambda=") != std::string::npos);
    // The result is the solve with the recorded lambda added: its residual is that of a backward-stable solve
    // (these systems keep a condition near guard().max_condition, so the solution itself depends on rounding).
    Md f = 0.5 * (in.m + in.m.transpose()) + lambda * Md::Identity(n, n);
    const double residual = (f * x.value() - y).cwiseAbs().maxCoeff();
    CHECK(residual <= 1e-12 * (f.cwiseAbs().maxCoeff() * x.value().cwiseAbs().maxCoeff() + 1.0));
    if (lambda >= 1e-3) CHECK_MAT_NEAR(x.value(), Md(f.llt().solve(y)), 1e-9 * (1 + x.value().cwiseAbs().maxCoeff()));
  }
}

TEST_CASE("the small systems accept a condition just under max_condition and regularise one just over it") {
  // The m x m factorisation's exact 1-norm condition (closed form at 2 x 2, substitutions at 3 x 3): definite
  // matrices on either side of the default bound 1e12, rotated off the axes.
  Rng rng(9);
  for (Index n : {2, 3})
    for (double condition : {2e11, 5e12}) {
      CAPTURE(n);
      CAPTURE(condition);
      std::vector<double> eigenvalues(static_cast<std::size_t>(n), 0.5);
      eigenvalues.front() = 1.0;
      eigenvalues.back() = 1.0 / condition;  // the 1-norm condition is within a factor n of the 2-norm one
      const Md m = with_eigenvalues(rng, eigenvalues);
      Tape<double> t;
      Var<double> x = solve_spd(t.constant(m), t.constant(rng.normal_matrix<double>(n, 1)));
      CHECK(x.value().allFinite());
      CHECK(t.guard_stats().regularized == (condition > 1e12 ? 1u : 0u));
    }
}

TEST_CASE("a well-conditioned 2 x 2 system is accepted at any scale") {
  // The 2 x 2 condition comes from F^-1 in closed form: scaled, so that its products neither overflow nor
  // underflow where the factorisation itself works.
  Rng rng(10);
  const Md base = with_eigenvalues(rng, {2.0, 0.5});
  for (double scale : {1e-200, 1e-30, 1.0, 1e30, 1e200}) {
    CAPTURE(scale);
    Tape<double> t;
    Var<double> x = solve_spd(t.constant(Md(base * scale)), t.constant(Md::Ones(2, 1)));
    CHECK(t.guard_stats().regularized == 0);
    CHECK_MAT_NEAR(Md(x.value() * scale), Md(base.llt().solve(Md::Ones(2, 1))), 1e-12);
  }
}

TEST_CASE("backward differentiates the regularised function and does not refactorise") {
  Rng rng(3);
  Param<double> m("m", with_eigenvalues(rng, {2.0, 1.0, 0.5, 1e-14})), y("y", rng.normal_matrix<double>(4, 2));
  Md seed = rng.normal_matrix<double>(4, 2);
  Tape<double> t;
  Var<double> x = solve_spd(t.param(m), t.param(y));
  const double lambda = x.guard_lambda();
  REQUIRE(lambda > 0);
  const auto solves = t.guard_stats().solves;
  t.backward(x, seed);
  CHECK(t.guard_stats().solves == solves);  // backward reuses the stored factor

  // The same function written out: (sym(M) + lambda I)^-1 Y, which is well enough conditioned to need no guard.
  Param<double> m2("m2", m.value), y2("y2", y.value);
  Tape<double> t2;
  Var<double> x2 = solve_spd(add(t2.param(m2), t2.constant(lambda * Md::Identity(4, 4))), t2.param(y2));
  REQUIRE(t2.guard_stats().regularized == 0);
  t2.backward(x2, seed);
  const double scale = 1 + m2.grad.cwiseAbs().maxCoeff();
  CHECK_MAT_NEAR(m.grad, m2.grad, 1e-8 * scale);
  CHECK_MAT_NEAR(y.grad, y2.grad, 1e-8 * scale);
}

TEST_CASE("adjoints leaving a guarded node are clipped to the configured norm and counted") {
  Rng rng(4);
  Param<double> m("m", with_eigenvalues(rng, {2.0, 1.0, 0.5})), y("y", rng.normal_matrix<double>(3, 1));
  Tape<double> t;
  t.guard().clip_norm = 10.0;
  Var<double> x = solve_spd(t.param(m), t.param(y));
  t.backward(x, Md::Constant(3, 1, 1e6));
  CHECK(t.guard_stats().clipped == 2);  // the adjoint of M and of Y
  CHECK(m.grad.norm() == doctest::Approx(10.0));
  CHECK(y.grad.norm() == doctest::Approx(10.0));

  m.zero_grad();
  y.zero_grad();
  t.reset_guard_stats();
  t.backward(x, Md::Constant(3, 1, 1e-3));
  CHECK(t.guard_stats().clipped == 0);
  CHECK(y.grad.norm() < 10.0);
}

TEST_CASE("guard counters survive tape resets and can be reset") {
  Tape<double> t;
  for (int i = 0; i < 3; ++i) {
    solve_spd(t.constant(Md::Zero(2, 2)), t.constant(Md::Ones(2, 1)));
    t.reset();
  }
  CHECK(t.guard_stats().regularized == 3);
  CHECK(t.guard_stats().max_lambda > 0);
  t.reset_guard_stats();
  CHECK(t.guard_stats().regularized == 0);
  CHECK(t.guard_stats().solves == 0);
  CHECK(t.guard_stats().max_lambda == 0);
}

TEST_CASE("non-finite inputs are counted and their adjoints are zeroed, never passed on") {
  Tape<double> t;
  Param<double> m("m", Md::Identity(2, 2)), y("y", Md::Ones(2, 1));
  m.value(0, 1) = std::nan("");
  Var<double> x = solve_spd(t.param(m), t.param(y));
  CHECK_FALSE(x.value().allFinite());
  CHECK(t.guard_stats().non_finite >= 1);
  t.backward(x, Md::Ones(2, 1));
  CHECK(m.grad.allFinite());
  CHECK(y.grad.allFinite());
  CHECK(t.guard_stats().non_finite >= 3);
}

TEST_CASE("the general solve regularises a singular matrix") {
  Tape<double> t;
  Md singular{{1.0, 2.0}, {2.0, 4.0}};
  Var<double> x = solve(t.constant(singular), t.constant(Md::Ones(2, 1)));
  CHECK(x.value().allFinite());
  CHECK(x.guard_lambda() > 0);
  CHECK(t.guard_stats().regularized == 1);
  Var<double> inv = inverse(t.constant(singular));
  CHECK(inv.value().allFinite());
  CHECK(t.guard_stats().regularized == 2);
}

TEST_CASE("float solves use a condition bound that suits float") {
  Tape<float> t;
  CHECK(t.guard().max_condition < 1e8);
  Matrix<float> m{{1.0f, 0.0f}, {0.0f, 1e-9f}};
  Var<float> x = solve_spd(t.constant(m), t.constant(Matrix<float>::Ones(2, 1)));
  CHECK(x.value().allFinite());
  CHECK(t.guard_stats().regularized == 1);
}
