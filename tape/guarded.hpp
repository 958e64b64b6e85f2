#pragma once
// Guarded factorisations for op authors (docs/design.md §3, "Guarded solve / inverse"): the pieces solve_spd and
// solve are made of, for ops that solve many small systems inside one node (the fused Riccati node of
// koopman/riccati.cpp). They read the guard settings and update the guard counters of the builder's tape.
//
// Every guarded factorisation runs the same loop, regularise_until_accepted(): factorise M, and while the result
// is not acceptable (the factorisation failed, or its condition estimate is above guard().max_condition) try
// again with M + lambda I for a growing lambda. lambda is a power of two, so it is constant near any point and a
// backward rule that differentiates the regularised matrix differentiates exactly the function evaluated.

#include <algorithm>
#include <cmath>

#include "koop/tape/op_builder.hpp"

namespace koop {

/// Factorises sym(M) + lambda I into the lower triangle of l (n x n) as solve_spd does: lambda from t.guard(),
/// the events counted in t.guard_stats(), temporaries from t.scratch(). Returns lambda; l is NaN if M is not finite.
template <class S>
double guarded_cholesky(const OpBuilder<S>& t, ConstMatMap<S> m, MatMap<S> l);
/// x := (L L^T)^-1 x for the lower-triangular factor L of guarded_cholesky.
template <class S>
void cholesky_solve(ConstMatMap<S> l, MatMap<S> x);
/// What a guarded node does to each adjoint leaving it: zeroed if not finite, else scaled down to
/// t.guard().clip_norm; either event is counted in t.guard_stats().
template <class S>
void guard_adjoint(const OpBuilder<S>& t, MatMap<S> g);

/// Starts a guarded factorisation of M: counts it in t.guard_stats() and returns true, or, if M holds a NaN or an
/// Inf, counts a non-finite event and returns false (the caller then leaves its factor NaN and uses lambda 0).
template <class S>
bool begin_guarded_factorisation(const OpBuilder<S>& t, ConstMatMap<S> m) {
  GuardStats& st = t.guard_stats();
  ++st.solves;
  st.last_lambda = 0;
  if (m.allFinite()) return true;
  ++st.non_finite;
  return false;
}

namespace detail {

/// Smallest power of two >= x (x > 0).
inline double pow2_at_least(double x) { return std::ldexp(1.0, static_cast<int>(std::ceil(std::log2(x)))); }

/// The lambda to try after `attempt` failures, for a matrix of 1-norm `scale`; the last one, after
/// guard.max_tries, makes any symmetric matrix diagonally dominant and so definite.
inline double next_lambda(double lambda, int attempt, double scale, const GuardConfig& guard) {
  if (attempt == 0) return pow2_at_least(10.0 * scale / guard.max_condition);
  if (attempt < guard.max_tries) return lambda * 16.0;
  return pow2_at_least(2.0 * scale + lambda);
}

}  // namespace detail

/// The regularise-and-retry loop of every guarded factorisation. `factorise(lambda)` factorises M + lambda I and
/// says whether the result is acceptable; it is called with lambda = 0, then with the guard's growing sequence
/// (relative to `norm`, the 1-norm of M) until it accepts or the last-resort lambda has been tried. Counts the
/// regularisation in t.guard_stats() and returns the lambda of the last factorisation made.
template <class S, class Factorise>
double regularise_until_accepted(const OpBuilder<S>& t, double norm, Factorise&& factorise) {
  const GuardConfig& g = t.guard();
  const double scale = norm > 0 ? norm : 1.0;
  double lambda = 0;
  for (int attempt = 0;; ++attempt) {
    if (factorise(lambda) || attempt > g.max_tries) break;
    lambda = detail::next_lambda(lambda, attempt, scale, g);
  }
  if (lambda > 0) {
    GuardStats& st = t.guard_stats();
    ++st.regularized;
    st.last_lambda = lambda;
    st.max_lambda = std::max(st.max_lambda, lambda);
  }
  return lambda;
}

}  // namespace koop
