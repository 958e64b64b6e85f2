#include "koop/koopman/residual.hpp"

namespace koop::koopman {

template <class S>
KoopmanResidual<S>::KoopmanResidual(const std::string& name, const Def& def, Rng& rng)
    : koopman(name + ".koopman", def.koopman, rng), residual(name + ".residual",
               nn::Mlp<S>::Def::layers(def.koopman.state_dim, def.hidden, def.koopman.action_dim, def.activation,
                                       def.output_gain),
               rng) {}

template <class S>
KoopmanForward<S> KoopmanResidual<S>::forward(Tape<S>& t, Var<S> x, const Transitions<S>* fit_batch) {
  KoopmanForward<S> f = koopman.forward(t, x, fit_batch);
  f.u += residual(t, x);
  return f;
}

template <class S>
void KoopmanResidual<S>::act(std::span<const S> x, std::span<S> u) {
  koopman.act(x, u);
  const Matrix<S>& r = residual.infer(Eigen::Map<const Matrix<S>>(x.data(), 1, static_cast<Index>(x.size())), ws_);
  Eigen::Map<Matrix<S>>(u.data(), 1, static_cast<Index>(u.size())) += r;
}

template <class S>
void KoopmanResidual<S>::act_batch(const Eigen::Ref<const Matrix<S>>& x, Eigen::Ref<Matrix<S>> u) {
  koopman.act_batch(x, u);
  u += residual.infer(x, ws_);
}

template <class S>
nn::ParamList<S> KoopmanResidual<S>::network_params() {
  nn::ParamList<S> out = koopman.network_params();
  residual.collect(out);
  return out;
}

template <class S>
nn::ParamList<S> KoopmanResidual<S>::residual_params() {
  nn::ParamList<S> out;
  residual.collect(out);
  return out;
}

template <class S>
nn::ParamList<S> KoopmanResidual<S>::params() {
  nn::ParamList<S> out = koopman.params();
  residual.collect(out);
  return out;
}

template class KoopmanResidual<float>;
template class KoopmanResidual<double>;

}  // namespace koop::koopman
