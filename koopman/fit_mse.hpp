#pragma once
// The fit loss of the latent dynamics as one node: mean((z' - z A^T - u B^T)^2) over every element of the rows a
// mask keeps. The composed ops cost two products, two transposes and four elementwise nodes per minibatch, several
// times the arithmetic at the usual latent sizes (k 4 to 16, minibatches of 64 to 256).

#include "koop/tape/ops.hpp"

namespace koop::koopman {

/// The mean over every element of (z_next - z A^T - u B^T)^2 for z, z_next N x k, u N x m, A k x k, B k x m, or,
/// with an N x 1 `mask` of weights (a constant, such as 1 and 0), sum_r mask_r |row r|^2 / (max(1, sum mask) k).
/// A 1 x 1 result, differentiable in every input but the mask. Throws koop::Error on sizes that do not fit.
template <class S>
Var<S> linear_fit_mse(Var<S> z, Var<S> z_next, Var<S> u, Var<S> a, Var<S> b, Var<S> mask = {});

}  // namespace koop::koopman
