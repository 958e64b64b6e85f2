#pragma once
// SAC's tape expressions: the tanh-squashed Gaussian's log-density and the three losses, each written as its
// equation (Haarnoja et al. 2018, "Soft Actor-Critic Algorithms and Applications", Eqs. 5, 7 and 18).

#include <numbers>

#include "koop/tape/ops.hpp"

namespace koop::rl {

/// log pi(a | s) of a = tanh(u), u ~ N(mean, exp(log_std)), one value per row (N x 1):
/// log N(u; mean, std) - sum_j log(1 - tanh(u_j)^2), with log(1 - tanh^2 u) = 2 (log 2 - u - softplus(-2u)) exactly
/// and without overflow. (The env's affine map of a onto its bounds adds a constant, left out as everywhere.)
template <class S>
Var<S> squashed_log_prob(Var<S> u, Var<S> mean, Var<S> log_std) {
  const Var<S> log_det = S(2) * sum(S(std::numbers::ln2) - u - softplus(S(-2) * u), Dim::Cols);
  return gaussian_log_prob(u, mean, log_std) - log_det;
}

/// One critic's loss: mean (Q_i(s, a) - y)^2 against the soft target y (a constant).
template <class S>
Var<S> critic_loss(Var<S> q, Var<S> y) {
  return mse(q, y);
}

/// The actor's loss: mean(alpha log pi(a~ | s) - min(Q1, Q2)(s, a~)), a~ the reparameterised sample.
template <class S>
Var<S> actor_loss(Var<S> log_pi, Var<S> min_q, S alpha) {
  return mean(alpha * log_pi - min_q);
}

}  // namespace koop::rl
