#pragma once
// The control QP of a box-constrained LQR step: min ½ xᵀHx + qᵀx subject to lo <= x <= hi, by projected Newton
// (Bertsekas 1982; the boxQP of control-limited DDP and mpc.pytorch's pnqp): Newton steps on the free coordinates,
// a projected Armijo backtracking, the clamped set re-read from the gradient at every iterate.

#include "koop/core/eigen.hpp"

namespace koop::il {

template <class S>
using Vector = Eigen::Matrix<S, Eigen::Dynamic, 1>;

struct BoxQpDef {
  int iterations = 20;       ///< Newton steps at most
  double tolerance = 1e-10;  ///< stop when the free gradient's norm is below tolerance * (1 + |q|)
  int backtracks = 20;       ///< halvings of a projected step before giving up on it
};

/// What box_qp() reports.
struct BoxQpResult {
  int iterations = 0;        ///< Newton steps taken
  bool converged = false;    ///< the free gradient fell below the tolerance (or every coordinate is clamped)
  double regularized = 0;    ///< the lambda added to the free block to factorise it (0: none)
};

/// Solves the box QP in place: x holds the warm start (clamped into the box first) and receives the solution;
/// free(i) is set to 1 where coordinate i is not held at a bound by the gradient (the set whose Newton system
/// gives the feedback gain), 0 where it is. H must be symmetric; a free block that is not positive definite is
/// regularised with lambda*I. Throws koop::Error naming the argument on wrong sizes, lo > hi or NaN.
template <class S>
BoxQpResult box_qp(const Eigen::Ref<const Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>>& h,
                   const Eigen::Ref<const Vector<S>>& q, const Eigen::Ref<const Vector<S>>& lo,
                   const Eigen::Ref<const Vector<S>>& hi, Eigen::Ref<Vector<S>> x, Eigen::Ref<Vector<S>> free,
                   const BoxQpDef& def = {});

/// Solves H_ff X = Y for the symmetric block H_ff by Cholesky, adding lambda*I (from 1e-9 |H|, times 10 per try)
/// when it is not positive definite; returns the lambda used (0 if none).
template <class S>
double solve_spd_block(const Eigen::Ref<const Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>>& h,
                       Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>& y);

}  // namespace koop::il
