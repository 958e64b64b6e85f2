#pragma once
// The finite-horizon LQR backward recursion (DESIGN.md section 6), recorded on a tape:
//
//   S_T = Q, s_T = Q g
//   M   = B^T S B + R                      (guarded SPD solve)
//   [K_t k_t] = M^-1 [B^T S A, B^T s]
//   S_t = sym(Q + A^T S A - (B^T S A)^T K_t)  (= sym(A^T S (A - B K_t) + Q), with one k^3 product fewer)
//   s_t = (A - B K_t)^T s + Q g
//
// RiccatiSolver computes the same graph in double, whatever the caller's scalar type, as one node on the caller's
// tape with a hand-written adjoint: the k x k recursion is tiny, float overflows where double does not, and a node
// per step costs more than the arithmetic at these sizes.

#include "tape/ops.hpp"

namespace koop::koopman {

/// The first-step gains and the cost-to-go terms of the recursion.
template <class S>
struct RiccatiTerms {
  Var<S> K0;  ///< m x k feedback
  Var<S> k0;  ///< m x 1 feedforward
  Var<S> S0;  ///< k x k quadratic cost-to-go
  Var<S> s0;  ///< k x 1 linear cost-to-go
};

/// The recursion on one tape. A k x k, B k x m, Q k x k, R m x m, qg = Q g (k x 1), horizon T >= 1.
template <class S>
RiccatiTerms<S> riccati(Var<S> a, Var<S> b, Var<S> q, Var<S> r, Var<S> qg, int horizon);

/// Runs the recursion in double and records it on the caller's tape as a single node whose values, gradients and
/// guard events are those of riccati() on a double tape. Guard events of the inner solves are added to the
/// caller's tape counters. What the backward pass needs lives in the caller's tape, so calls on several tapes may
/// interleave. Not thread-safe.
template <class S>
class RiccatiSolver {
 public:
  /// The terms for the given matrices (see riccati()).
  RiccatiTerms<S> operator()(Var<S> a, Var<S> b, Var<S> q, Var<S> r, Var<S> qg, int horizon);
  /// Guard settings of the inner double-precision solves.
  GuardConfig& guard() { return inner_.guard(); }

 private:
  Tape<double> inner_;  // lends its guard settings and counters, and scratch for the factorisations
};

}  // namespace koop::koopman
