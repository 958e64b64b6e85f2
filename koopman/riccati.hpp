#pragma once
// The finite-horizon LQR backward recursion (DESIGN.md section 6), recorded on a tape:
//
//   S_T = Q, s_T = Q g
//   M   = B^T S B + R                      (guarded SPD solve)
//   [K_t k_t] = M^-1 [B^T S A, B^T s]
//   S_t = sym(Q + A^T S A - (B^T S A)^T K_t)  (= sym(A^T S (A - B K_t) + Q), with one k^3 product fewer)
//   s_t = (A - B K_t)^T s + Q g
//
// RiccatiSolver runs it in double on a tape of its own, whatever the caller's scalar type, and appears on the
// caller's tape as one node: the k x k recursion is tiny, and float overflows where double does not.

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

/// Runs the recursion in double on its own tape and records it on the caller's tape as a single node.
/// Guard events of the inner solves are added to the caller's tape counters. Several calls may share one
/// caller tape; using a second caller tape before the first one's backward makes the first one's nodes stale
/// (an error, never a wrong gradient). Not thread-safe.
template <class S>
class RiccatiSolver {
 public:
  /// The terms for the given matrices (see riccati()).
  RiccatiTerms<S> operator()(Var<S> a, Var<S> b, Var<S> q, Var<S> r, Var<S> qg, int horizon);
  /// Guard settings of the inner double-precision solves.
  GuardConfig& guard() { return inner_.guard(); }

 private:
  Tape<double> inner_;
  std::uint64_t outer_uid_ = 0;
  std::uint32_t outer_generation_ = 0;
};

}  // namespace koop::koopman
