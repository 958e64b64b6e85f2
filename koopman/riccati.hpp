#pragma once
// The finite-horizon LQR backward recursion (docs/design.md §6), recorded on a tape:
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

#include "koop/tape/ops.hpp"

namespace koop::koopman {

namespace riccati_detail {
/// S0 and s0 of a solver call, left for their first read (internal; in the caller's tape arena): form(state) fills
/// them into the solver's node.
struct DeferredCostToGo {
  void (*form)(void* state) = nullptr;
  void* state = nullptr;
  bool done = false;
};
}  // namespace riccati_detail

/// The first-step gains and the cost-to-go terms of the recursion. The solvers record all four as one node and
/// slice each on its first use: a slice is a node and a copy, and a policy reads only the gains (lqr_control reads
/// them from the node itself). A part first read inside a NoGrad scope is recorded without a gradient.
template <class S>
class RiccatiTerms {
 public:
  RiccatiTerms() = default;
  /// Four separate terms (riccati()).
  RiccatiTerms(Var<S> K0, Var<S> k0, Var<S> S0, Var<S> s0) : parts_{K0, k0, S0, s0} {}
  /// The solvers' (m + k) x (k + 1) node [K0 k0; S0 s0]; with `deferred`, S0 and s0 are formed in it on the first
  /// read of either (until then that block of the node is NaN).
  RiccatiTerms(Var<S> packed, Index m, riccati_detail::DeferredCostToGo* deferred = nullptr)
      : packed_(packed), m_(m), from_packed_(true), deferred_(deferred) {}

  Var<S> K0() const { return part(0); }  ///< m x k feedback
  Var<S> k0() const { return part(1); }  ///< m x 1 feedforward
  Var<S> S0() const { return part(2); }  ///< k x k quadratic cost-to-go
  Var<S> s0() const { return part(3); }  ///< k x 1 linear cost-to-go
  /// The solvers' node [K0 k0; S0 s0], or empty (riccati()). Read S0 or s0 first where they must be in it.
  Var<S> packed() const { return packed_; }
  /// Whether the terms are a solver's one node (else riccati()'s four).
  bool is_packed() const { return from_packed_; }
  /// The number of controls m.
  Index controls() const { return from_packed_ ? m_ : parts_[0].rows(); }

 private:
  Var<S> part(int i) const;
  Var<S> packed_;
  Index m_ = 0;
  bool from_packed_ = false;
  riccati_detail::DeferredCostToGo* deferred_ = nullptr;  // shared by copies
  mutable Var<S> parts_[4];  // sliced from packed_ on first use
};

/// u = k0^T - z K0^T for latents z (N x k), the control law of the first step: one node when the terms are a
/// solver's (no slices), the composed ops otherwise.
template <class S>
Var<S> lqr_control(Var<S> z, const RiccatiTerms<S>& terms);

/// The recursion on one tape. A k x k, B k x m, Q k x k, R m x m, qg = Q g (k x 1), horizon T >= 1.
template <class S>
RiccatiTerms<S> riccati(Var<S> a, Var<S> b, Var<S> q, Var<S> r, Var<S> qg, int horizon);

/// Runs the recursion in double and records it on the caller's tape as a single node whose values (S0 and s0 once
/// read through the terms: see RiccatiTerms), gradients and guard events are those of riccati() on a double tape.
/// Guard events of the inner solves are added to the caller's tape counters. What the backward pass needs lives in
/// the caller's tape, so calls on several tapes may interleave. Not thread-safe.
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
