#pragma once
// Problems the iLQR tests share: linear dynamics written as a one-layer identity MLP, a small tanh network of the
// MpcPendulum's sizes, and quadratic costs.

#include <cmath>

#include "koop/core/rng.hpp"
#include "koop/il/ilqr.hpp"

namespace koop::il::test {

using Md = Matrix<double>;
using Vd = Eigen::VectorXd;

/// A linear model x' = A x + B u as an MLP with one identity layer (weight [A B]^T, no bias).
inline nn::Mlp<double> linear_net(const Md& a, const Md& b) {
  Rng rng(1);
  nn::Mlp<double>::Def d = nn::Mlp<double>::Def::layers(a.rows() + b.cols(), {}, a.rows(), nn::Activation::Tanh);
  nn::Mlp<double> net("f", d, rng);
  Md w(a.rows() + b.cols(), a.rows());
  w << a.transpose(), b.transpose();
  net.layers[0].weight.value = w;
  net.layers[0].bias.value.setZero();
  return net;
}

/// A random stable-ish linear system: A = 0.9 Q for an orthogonal-like Q plus noise, B ~ N(0, 0.5^2).
inline void random_linear(Rng& rng, Index n, Index m, Md& a, Md& b) {
  a = Md::Identity(n, n) + rng.normal_matrix<double>(n, n, 0.15);
  b = rng.normal_matrix<double>(n, m, 0.5);
}

/// A tanh network (n + m) -> hidden -> hidden -> n with a small output layer: mild residual dynamics.
inline nn::Mlp<double> tanh_net(Index n, Index m, Index hidden, std::uint64_t seed,
                                nn::Activation act = nn::Activation::Tanh) {
  Rng rng(seed);
  return nn::Mlp<double>("f", nn::Mlp<double>::Def::layers(n + m, {hidden, hidden}, n, act, 0.1), rng);
}

/// ½ τᵀ C τ + cᵀ τ with C = diag(w).
inline QuadCost<double> diagonal_cost(const Vd& w, const Vd& c) {
  return QuadCost<double>{Md(w.asDiagonal()), Md(c)};
}

/// MpcPendulum's cost over τ = (cos θ, sin θ, θ̇, u): C = diag(1, 1, 0.1, 0.001), c = (−1, 0, 0, 0).
inline QuadCost<double> pendulum_cost() {
  return diagonal_cost(Vd{{1, 1, 0.1, 0.001}}, Vd{{-1, 0, 0, 0}});
}

/// Bounds ±b on m controls.
inline Vd bound(Index m, double b) { return Vd::Constant(m, b); }

}  // namespace koop::il::test
