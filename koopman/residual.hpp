#pragma once
// The Koopman residual policy (paper section IV-D): the Koopman LQR output plus an MLP that learns what the
// linear-quadratic structure misses, u = Koopman(x) + MLP(x).

#include "koop/koopman/koopman_lqr.hpp"

namespace koop::koopman {

/// KoopmanResidual<S>::Def: the Koopman part's settings and the residual MLP's, for either scalar type.
struct KoopmanResidualDef {
  KoopmanLqrDef koopman;
  std::vector<Index> hidden = {64, 64};
  nn::Activation activation = nn::Activation::Tanh;
  double output_gain = 0.01;  ///< small, so training starts from the Koopman policy
};

template <class S>
class KoopmanResidual {
 public:
  /// Shared by float and double modules.
  using Def = KoopmanResidualDef;

  /// A Koopman module `name`.koopman and a residual MLP `name`.residual.
  KoopmanResidual(const std::string& name, const Def& def, Rng& rng);

  /// The Koopman forward pass with u replaced by the sum of both parts.
  KoopmanForward<S> forward(Tape<S>& t, Var<S> x, const Transitions<S>* fit_batch = nullptr);
  /// The summed policy output (N x m).
  Var<S> policy(Tape<S>& t, Var<S> x) { return forward(t, x).u; }
  /// Both parts for one state, tape-free and allocation-free once warm.
  void act(std::span<const S> x, std::span<S> u);
  /// act() on Eigen vectors (x of n, u of m entries).
  void act(const Eigen::Ref<const Eigen::Matrix<S, Eigen::Dynamic, 1>>& x,
           Eigen::Ref<Eigen::Matrix<S, Eigen::Dynamic, 1>> u) {
    act(std::span<const S>(x.data(), static_cast<std::size_t>(x.size())),
        std::span<S>(u.data(), static_cast<std::size_t>(u.size())));
  }

  /// act() for a batch of states (N x n) into u (N x m).
  void act_batch(const Eigen::Ref<const Matrix<S>>& x, Eigen::Ref<Matrix<S>> u);
  /// phi, decoder and the residual MLP.
  nn::ParamList<S> network_params();
  /// The residual MLP alone (the paper gives it weight decay 0.05).
  nn::ParamList<S> residual_params();
  /// A, B, Q, R and the goal.
  nn::ParamList<S> koopman_params() { return koopman.koopman_params(); }
  /// Everything.
  nn::ParamList<S> params();

  KoopmanLqr<S> koopman;
  nn::Mlp<S> residual;

 private:
  typename nn::Mlp<S>::Workspace ws_;
};

}  // namespace koop::koopman
