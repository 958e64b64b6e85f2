#pragma once
// The Riccati recursion of riccati.hpp for a block-diagonal A given in the compact 2 x k form of block_diagonal.hpp,
// as one node with a hand-written adjoint. With A's blocks 2 x 2 at most, A^T S A and every other product with A
// cost O(k^2) instead of O(k^3), so a step is O(k^2 m + m^3) instead of O(k^3).
//
// Values, gradients (with respect to the compact blocks, B, Q, R and Qg) and guard events are those of
// RiccatiSolver (and so of riccati()) on the dense A = block_diagonal(blocks, pairs), up to rounding: the same
// guarded Cholesky of M = B^T S B + R, the same adjoint guard on the same solves, the same non-finite checks
// (tests/koopman/riccati_blocks_test.cpp checks this). Q is taken as given (symmetric in every policy).

#include "koop/koopman/riccati.hpp"

namespace koop::koopman {

/// One-node Riccati recursion for a block-diagonal A, in double whatever the tape's scalar. Not thread-safe.
template <class S>
class BlockRiccatiSolver {
 public:
  /// The terms of riccati(block_diagonal(blocks, pairs), b, q, r, qg, horizon): blocks 2 x k compact with `pairs`
  /// 2 x 2 blocks, B k x m, Q k x k, R m x m, qg k x 1, horizon >= 1. Throws koop::Error on mismatched shapes.
  RiccatiTerms<S> operator()(Var<S> blocks, Index pairs, Var<S> b, Var<S> q, Var<S> r, Var<S> qg, int horizon);
  /// Guard settings of the inner double-precision solves.
  GuardConfig& guard() { return inner_.guard(); }

 private:
  Tape<double> inner_;  // lends its guard settings and counters, and scratch for the factorisations
};

}  // namespace koop::koopman
