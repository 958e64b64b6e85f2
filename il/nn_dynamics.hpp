#pragma once
// Learned dynamics x' = f(x, u) from an MLP over the row [x u]: its value and Jacobian without a tape (what the
// iLQR iterations linearise), and the same on a tape, differentiable in the weights (what the gradient through the
// MPC solution records).

#include <vector>

#include "koop/nn/linear.hpp"

namespace koop::il {

/// x' = net([x u]), or x' = x + net([x u]) with `residual`, for an MLP net: (n + m) -> n. Holds a reference to
/// the network (which must outlive it) and scratch buffers, so one object is not for concurrent use.
template <class S>
class NnDynamics {
 public:
  using Vec = Eigen::Matrix<S, Eigen::Dynamic, 1>;

  /// Dynamics of state size n and control size m over `net`; throws koop::Error unless net maps n + m to n.
  NnDynamics(nn::Mlp<S>& net, Index state_dim, Index action_dim, bool residual);

  /// n.
  Index state_dim() const { return n_; }
  /// m.
  Index action_dim() const { return m_; }
  /// Whether x' = x + net([x u]).
  bool residual() const { return residual_; }
  /// The network.
  nn::Mlp<S>& net() { return net_; }

  /// x' for one state and control, without a tape. Throws koop::Error on wrong sizes.
  void step(const Eigen::Ref<const Vec>& x, const Eigen::Ref<const Vec>& u, Eigen::Ref<Vec> x_next);
  /// x' and the Jacobian [df/dx df/du] (n x (n + m)) at (x, u), without a tape. Throws koop::Error on wrong sizes.
  void linearize(const Eigen::Ref<const Vec>& x, const Eigen::Ref<const Vec>& u, Eigen::Ref<Vec> x_next,
                 Eigen::Ref<Matrix<S>> jacobian);

  /// What record() puts on a tape for a batch of points.
  struct Taped {
    Var<S> next;                    ///< N x n: f at each row
    std::vector<Var<S>> jacobians;  ///< N entries, each (n + m) x n: the transposed Jacobian [df/dx df/du]^T
  };
  /// f and its Jacobians at the rows of z (N x (n + m)), on the tape: differentiable in the weights and in z.
  /// The Jacobians are formed only if `with_jacobians`. Throws koop::Error on a wrong width.
  Taped record(Tape<S>& t, Var<S> z, bool with_jacobians);

 private:
  void forward(const Eigen::Ref<const Vec>& x, const Eigen::Ref<const Vec>& u, bool jacobian);

  nn::Mlp<S>& net_;
  Index n_, m_;
  bool residual_;
  Vec z_;
  std::vector<Vec> h_;          // each layer's output
  std::vector<Vec> d_;          // each layer's activation derivative
  std::vector<Matrix<S>> j_;    // d h_l / d z
};

extern template class NnDynamics<float>;
extern template class NnDynamics<double>;

}  // namespace koop::il
