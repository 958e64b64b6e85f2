#pragma once
// Block-diagonal latent dynamics (Def::dynamics = Dynamics::BlockDiagonal): A is block-diagonal with `pairs`
// 2 x 2 blocks first and 1 x 1 blocks after, the eigenvalue parameterisation of deep Koopman models (Lusch, Kutz,
// Brunton 2018). Block j < pairs is the rotation-scaling  rho_j [cos th_j  -sin th_j; sin th_j  cos th_j], whose
// eigenvalues are rho_j e^(+-i th_j); block i >= pairs is the real eigenvalue rho_i.
//
// The compact form of such an A (any 2 x 2 blocks, not only rotation-scalings) is a 2 x k matrix C: columns 2j and
// 2j+1 of C are A's block j, that is C(r, c) = A(2j + r, c) for c in {2j, 2j+1}; for a 1 x 1 block at i >= 2 pairs,
// C(0, i) = A(i, i) and C(1, i) is ignored (0 where these functions write it). BlockRiccatiSolver (riccati_blocks.hpp)
// reads A in this form.

#include "koop/tape/ops.hpp"

namespace koop::koopman {

/// The compact 2 x k form of rotation-scaling blocks: radius 1 x (pairs + singles) (rho, signed), angle 1 x pairs
/// (th, radians); k = 2 pairs + singles.
template <class S>
Var<S> rotation_blocks(Var<S> radius, Var<S> angle);

/// The k x k matrix A of a compact 2 x k block-diagonal form with `pairs` 2 x 2 blocks (zero outside the blocks).
template <class S>
Var<S> block_diagonal(Var<S> blocks, Index pairs);

/// block_diagonal() on plain matrices.
template <class S>
Matrix<S> block_diagonal_matrix(const Matrix<S>& blocks, Index pairs);

/// Throws koop::Error unless `blocks` is 2 x k with 0 <= 2 pairs <= k; `what` names the caller.
void check_block_layout(const char* what, Index rows, Index cols, Index pairs);

}  // namespace koop::koopman
