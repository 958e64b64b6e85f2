// Rule table: guarded solves and inverses. The m x m systems of the Riccati recursion are SPD in theory and
// ill-conditioned in practice. Forward factorises (Cholesky for the _spd ops, partial-pivot LU otherwise) through
// the one regularise-and-retry loop of tape/guarded.hpp, adding lambda*I when the factor fails or its condition
// estimate exceeds guard().max_condition; lambda is a power of two, so it is constant near any point and the
// backward rules below are the exact derivative of the function evaluated. Adjoints leaving a guarded node are
// clipped to guard().clip_norm; non-finite ones are zeroed. Every event is counted in guard_stats().

#include <Eigen/Cholesky>
#include <Eigen/LU>

#include <cmath>
#include <limits>

#include "koop/tape/guarded.hpp"
#include "koop/tape/ops_detail.hpp"

namespace koop {

using detail::Shape;
using detail::shape;
using detail::square_shape;

namespace {

template <class M>
double norm1(const M& m) {
  return static_cast<double>(m.cwiseAbs().colwise().sum().maxCoeff());
}

/// Up to this size plain substitution loops solve with L; Eigen's blocked triangular solves spend more on
/// packing and blocking than on arithmetic there (the m x m systems of the Riccati recursion are 1..8 wide).
constexpr Index kSubstitutionMax = 16;

/// x := (L L^T)^-1 x for the lower-triangular factor L.
template <class S, class X>
void chol_solve(const Eigen::Ref<const Matrix<S>>& l, X&& x) {
  const Index n = l.rows();
  if (n > kSubstitutionMax) {
    l.template triangularView<Eigen::Lower>().solveInPlace(x);
    l.transpose().template triangularView<Eigen::Upper>().solveInPlace(x);
    return;
  }
  for (Index j = 0; j < x.cols(); ++j) {
    for (Index i = 0; i < n; ++i) {  // L z = x
      S v = x(i, j);
      for (Index p = 0; p < i; ++p) v -= l(i, p) * x(p, j);
      x(i, j) = v / l(i, i);
    }
    for (Index i = n - 1; i >= 0; --i) {  // L^T y = z
      S v = x(i, j);
      for (Index p = i + 1; p < n; ++p) v -= l(p, i) * x(p, j);
      x(i, j) = v / l(i, i);
    }
  }
}

/// Condition estimate of L L^T whose 1-norm is `norm`: exact 1-norm condition for small sizes, else from diag(L).
template <class S>
double condition(const OpBuilder<S>& t, const Eigen::Ref<const Matrix<S>>& l, double norm) {
  const Index n = l.rows();
  if (n <= 32) {
    MatMap<S> inv(t.scratch(n * n), n, n);
    inv.setIdentity();
    chol_solve(l, inv);
    double c = norm * norm1(inv);
    return std::isfinite(c) ? c : std::numeric_limits<double>::infinity();
  }
  auto d = l.diagonal().cwiseAbs();
  double r = static_cast<double>(d.maxCoeff() / d.minCoeff());
  return r * r;
}

}  // namespace

namespace {

/// Up to this size guarded_cholesky factorises and estimates the condition in plain loops on the stack: the m x m
/// systems of the Riccati recursion (m the number of controls) are solved once per step, where Eigen's dynamic-size
/// LLT and the inverse for the condition estimate cost several times the arithmetic.
constexpr Index kTinyFactor = 4;

/// A symmetric matrix of at most kTinyFactor rows on the stack.
template <class S>
struct TinyMatrix {
  Index n = 0;
  S a[kTinyFactor][kTinyFactor];
};

/// l := the Cholesky factor of f + lambda I (lower triangular, zeros above), by the unblocked algorithm; whether
/// it exists and the exact 1-norm condition of L L^T (of f + lambda I itself at n 2; `condition`'s at this size to
/// rounding, `norm` being the 1-norm of f + lambda I) is at most max_condition. The condition's substitutions
/// multiply by the reciprocals of L's diagonal, and at n 2 it comes from F^-1 in closed form: a chain of dependent
/// divisions was most of the time of an m x m factorisation.
template <class S>
bool tiny_cholesky(const TinyMatrix<S>& f, double lambda, MatMap<S> l, double norm, double max_condition) {
  const Index n = f.n;
  S a[kTinyFactor][kTinyFactor];
  for (Index j = 0; j < n; ++j)
    for (Index i = j; i < n; ++i) a[i][j] = f.a[i][j] + (i == j ? static_cast<S>(lambda) : S(0));
  bool definite = true;
  for (Index c = 0; c < n && definite; ++c) {
    S x = a[c][c];
    for (Index p = 0; p < c; ++p) x -= a[c][p] * a[c][p];
    definite = x > S(0);  // false if not definite, or not finite (which the condition test would reject)
    if (!definite) break;
    a[c][c] = std::sqrt(x);
    for (Index i = c + 1; i < n; ++i) {
      S v = a[i][c];
      for (Index p = 0; p < c; ++p) v -= a[i][p] * a[c][p];
      a[i][c] = v / a[c][c];
    }
  }
  // l holds this attempt's factor, or as much of it as was formed (as Eigen's LLT leaves it), never an older one
  for (Index j = 0; j < n; ++j)
    for (Index i = 0; i < n; ++i) l(i, j) = i >= j ? a[i][j] : S(0);
  if (!definite) return false;
  if (n == 2) {  // (L L^T)^-1 = F^-1 in closed form, in double: no chain of divisions after the square roots
    // F scaled by a power of two near its largest entry (p, r > 0 here), so that p r neither overflows nor
    // underflows at any scale the factor handles
    const double p0 = static_cast<double>(f.a[0][0] + static_cast<S>(lambda)), q0 = static_cast<double>(f.a[1][0]),
                 r0 = static_cast<double>(f.a[1][1] + static_cast<S>(lambda));
    int e = 0;
    std::frexp(std::max(p0, r0), &e);
    const double p = std::ldexp(p0, -e), q = std::ldexp(q0, -e), r = std::ldexp(r0, -e), det = p * r - q * q;
    const double c = std::ldexp(norm, -e) * (std::max(p, r) + std::abs(q)) / det;
    return det > 0 && std::isfinite(c) && c <= max_condition;
  }
  S inv_diag[kTinyFactor];
  for (Index i = 0; i < n; ++i) inv_diag[i] = S(1) / a[i][i];
  double inv_norm = 0;  // the 1-norm of (L L^T)^-1, one column of the identity at a time
  for (Index j = 0; j < n; ++j) {
    S z[kTinyFactor];
    for (Index i = 0; i < n; ++i) {
      S v = i == j ? S(1) : S(0);
      for (Index p = 0; p < i; ++p) v -= a[i][p] * z[p];
      z[i] = v * inv_diag[i];
    }
    double column = 0;
    for (Index i = n - 1; i >= 0; --i) {
      S v = z[i];
      for (Index p = i + 1; p < n; ++p) v -= a[p][i] * z[p];
      z[i] = v * inv_diag[i];
      column += std::abs(static_cast<double>(z[i]));
    }
    inv_norm = std::max(inv_norm, column);
  }
  const double c = norm * inv_norm;
  return std::isfinite(c) && c <= max_condition;
}

}  // namespace

template <class S>
double guarded_cholesky(const OpBuilder<S>& t, ConstMatMap<S> m, MatMap<S> l) {
  if (!begin_guarded_factorisation(t, m)) {
    l.setConstant(std::numeric_limits<S>::quiet_NaN());
    return 0;
  }
  const Index n = m.rows();
  if (n <= kTinyFactor) {  // sym(M) and its 1-norm on the stack
    TinyMatrix<S> f;
    f.n = n;
    S largest = 0;
    for (Index j = 0; j < n; ++j) {
      S column = 0;
      for (Index i = 0; i < n; ++i) column += std::abs(f.a[i][j] = S(0.5) * (m(i, j) + m(j, i)));
      largest = std::max(largest, column);
    }
    const double f_norm = static_cast<double>(largest);
    return regularise_until_accepted(t, f_norm, [&](double lambda) {
      return tiny_cholesky<S>(f, lambda, l, f_norm + lambda, t.guard().max_condition);
    });
  }
  MatMap<S> f(t.scratch(n * n), n, n);
  f = S(0.5) * (m + m.transpose());
  const double f_norm = norm1(f);
  return regularise_until_accepted(t, f_norm, [&](double lambda) {
    l = f;
    l.diagonal().array() += static_cast<S>(lambda);
    Eigen::LLT<Eigen::Ref<Matrix<S>>> llt(l);
    return llt.info() == Eigen::Success && condition<S>(t, l, f_norm + lambda) <= t.guard().max_condition;
  });
}

template <class S>
void guard_adjoint(const OpBuilder<S>& t, MatMap<S> g) {
  GuardStats& st = t.guard_stats();
  if (!g.allFinite()) {
    g.setZero();
    ++st.non_finite;
    return;
  }
  const double norm = static_cast<double>(g.norm());
  if (norm > t.guard().clip_norm) {
    g *= static_cast<S>(t.guard().clip_norm / norm);
    ++st.clipped;
  }
}

template <class S>
void cholesky_solve(ConstMatMap<S> l, MatMap<S> x) {
  chol_solve<S>(l, x);
}

namespace {

/// d := -sym(a b^T), the adjoint of M for an output built from sym(M).
template <class S>
MatMap<S> minus_sym_outer(const OpBuilder<S>& t, const Eigen::Ref<const Matrix<S>>& a, const Eigen::Ref<const Matrix<S>>& b) {
  const Index n = a.rows();
  MatMap<S> ab(t.scratch(n * n), n, n), d(t.scratch(n * n), n, n);
  ab.noalias() = a * b.transpose();
  d = S(-0.5) * (ab + ab.transpose());
  return d;
}

/// Counts a non-finite result produced from finite inputs (a finite M with non-finite Y, or an overflow).
template <class S>
void count_non_finite(const OpBuilder<S>& t, ConstMatMap<S> m, ConstMatMap<S> out) {
  if (m.allFinite() && !out.allFinite()) ++t.guard_stats().non_finite;
}

}  // namespace

template <class S>
Var<S> solve_spd(Var<S> m, Var<S> y) {
  OpBuilder<S> t = detail::builder_of(m, y, "solve_spd");
  Shape sm = square_shape(t, m, "solve_spd"), sy = shape(t, y, "solve_spd");
  if (sy.rows != sm.rows)
    throw Error(fmt::format("solve_spd: M is {}x{} but Y is {}x{}", sm.rows, sm.cols, sy.rows, sy.cols));
  const Index n = sm.rows;
  Var<S> x = t.make("solve_spd", sy.rows, sy.cols, {m, y});
  MatMap<S> l(t.scratch(n * n), n, n);
  t.set_lambda(x, guarded_cholesky(t, t.val(m), l));
  t.out(x) = t.val(y);
  chol_solve<S>(l, t.out(x));
  count_non_finite(t, t.val(m), t.val(x));
  S* lp = l.data();
  return t.rule(x, [m, y, x, lp](OpBuilder<S>& t) {
    const Index n = t.val(m).rows(), p = t.val(x).cols();
    MatMap<S> g(t.scratch(n * p), n, p);  // G = F^-1 Xbar
    g = t.adj(x);
    chol_solve<S>(ConstMatMap<S>(lp, n, n), g);
    if (t.needs(m)) {
      MatMap<S> dm = minus_sym_outer<S>(t, g, t.val(x));
      guard_adjoint(t, dm);
      t.adj(m) += dm;
    }
    if (t.needs(y)) {
      guard_adjoint(t, g);
      t.adj(y) += g;
    }
  });
}

template <class S>
Var<S> inverse_spd(Var<S> m) {
  OpBuilder<S> t(m);
  const Index n = square_shape(t, m, "inverse_spd").rows;
  Var<S> x = t.make("inverse_spd", n, n, {m});
  MatMap<S> l(t.scratch(n * n), n, n);
  t.set_lambda(x, guarded_cholesky(t, t.val(m), l));
  t.out(x).setIdentity();
  chol_solve<S>(l, t.out(x));
  count_non_finite(t, t.val(m), t.val(x));
  return t.rule(x, [m, x](OpBuilder<S>& t) {
    const Index n = t.val(m).rows();
    MatMap<S> xbar_x(t.scratch(n * n), n, n);
    xbar_x.noalias() = t.adj(x) * t.val(x);
    MatMap<S> dm = minus_sym_outer<S>(t, t.val(x), xbar_x.transpose());  // -sym(X Xbar X), X symmetric
    guard_adjoint(t, dm);
    t.adj(m) += dm;
  });
}

template <class S>
Var<S> logdet_spd(Var<S> m) {
  OpBuilder<S> t(m);
  const Index n = square_shape(t, m, "logdet_spd").rows;
  Var<S> y = t.make("logdet_spd", 1, 1, {m});
  MatMap<S> l(t.scratch(n * n), n, n);
  t.set_lambda(y, guarded_cholesky(t, t.val(m), l));
  t.out(y)(0, 0) = S(2) * l.diagonal().array().log().sum();
  count_non_finite(t, t.val(m), t.val(y));
  S* lp = l.data();
  return t.rule(y, [m, y, lp](OpBuilder<S>& t) {
    const Index n = t.val(m).rows();
    MatMap<S> dm(t.scratch(n * n), n, n);  // ybar F^-1
    dm.setIdentity();
    chol_solve<S>(ConstMatMap<S>(lp, n, n), dm);
    dm *= t.adj(y)(0, 0);
    guard_adjoint(t, dm);
    t.adj(m) += dm;
  });
}

namespace {

/// LU-factorises M + lambda I, accepting when the reciprocal condition estimate is within the guard; returns lambda.
template <class S>
double guarded_lu(const OpBuilder<S>& t, ConstMatMap<S> m, Eigen::PartialPivLU<Matrix<S>>& lu) {
  if (!begin_guarded_factorisation(t, m)) {
    lu.compute(Matrix<S>::Identity(m.rows(), m.cols()) * std::numeric_limits<S>::quiet_NaN());
    return 0;
  }
  return regularise_until_accepted(t, norm1(m), [&](double lambda) {
    lu.compute(m + static_cast<S>(lambda) * Matrix<S>::Identity(m.rows(), m.cols()));
    const double rc = static_cast<double>(lu.rcond());
    return std::isfinite(rc) && rc * t.guard().max_condition >= 1.0;
  });
}

}  // namespace

template <class S>
Var<S> solve(Var<S> m, Var<S> y) {
  OpBuilder<S> t = detail::builder_of(m, y, "solve");
  Shape sm = square_shape(t, m, "solve"), sy = shape(t, y, "solve");
  if (sy.rows != sm.rows)
    throw Error(fmt::format("solve: M is {}x{} but Y is {}x{}", sm.rows, sm.cols, sy.rows, sy.cols));
  Var<S> x = t.make("solve", sy.rows, sy.cols, {m, y});
  Eigen::PartialPivLU<Matrix<S>> lu(sm.rows);
  t.set_lambda(x, guarded_lu(t, t.val(m), lu));
  t.out(x) = lu.solve(t.val(y));
  count_non_finite(t, t.val(m), t.val(x));
  return t.rule(x, [m, y, x, lu = std::move(lu)](OpBuilder<S>& t) {
    const Index n = t.val(m).rows(), p = t.val(x).cols();
    MatMap<S> g(t.scratch(n * p), n, p);  // G = F^-T Xbar
    g = lu.transpose().solve(t.adj(x));
    if (t.needs(m)) {
      MatMap<S> dm(t.scratch(n * n), n, n);
      dm.noalias() = -g * t.val(x).transpose();
      guard_adjoint(t, dm);
      t.adj(m) += dm;
    }
    if (t.needs(y)) {
      guard_adjoint(t, g);
      t.adj(y) += g;
    }
  });
}

template <class S>
Var<S> inverse(Var<S> m) {
  OpBuilder<S> t(m);
  const Index n = square_shape(t, m, "inverse").rows;
  Var<S> x = t.make("inverse", n, n, {m});
  Eigen::PartialPivLU<Matrix<S>> lu(n);
  t.set_lambda(x, guarded_lu(t, t.val(m), lu));
  t.out(x) = lu.inverse();
  count_non_finite(t, t.val(m), t.val(x));
  return t.rule(x, [m, x](OpBuilder<S>& t) {
    const Index n = t.val(m).rows();
    MatMap<S> xbar_xt(t.scratch(n * n), n, n), dm(t.scratch(n * n), n, n);
    xbar_xt.noalias() = t.adj(x) * t.val(x).transpose();
    dm.noalias() = -t.val(x).transpose() * xbar_xt;  // -X^T Xbar X^T
    guard_adjoint(t, dm);
    t.adj(m) += dm;
  });
}

#define KOOP_SOLVE(S)                                                    \
  template Var<S> solve_spd(Var<S>, Var<S>);                             \
  template Var<S> inverse_spd(Var<S>);                                   \
  template Var<S> logdet_spd(Var<S>);                                    \
  template Var<S> solve(Var<S>, Var<S>);                                 \
  template Var<S> inverse(Var<S>);                                       \
  template double guarded_cholesky(const OpBuilder<S>&, ConstMatMap<S>, MatMap<S>); \
  template void cholesky_solve(ConstMatMap<S>, MatMap<S>);                         \
  template void guard_adjoint(const OpBuilder<S>&, MatMap<S>);
KOOP_SOLVE(float)
KOOP_SOLVE(double)

}  // namespace koop
