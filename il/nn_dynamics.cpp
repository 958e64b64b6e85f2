#include "koop/il/nn_dynamics.hpp"

#include <fmt/format.h>

namespace koop::il {

namespace {

using nn::Activation;

/// a'(pre) from the pre-activation and the activation's output, elementwise, without a tape.
template <class S, class V>
void derivative(Activation act, const V& pre, const V& out, V& d) {
  switch (act) {
    case Activation::Identity: d.setOnes(); break;
    case Activation::Tanh: d = S(1) - out.array().square(); break;
    case Activation::Relu: d = (pre.array() > S(0)).template cast<S>(); break;
    case Activation::Elu: d = (pre.array() > S(0)).select(S(1), out.array() + S(1)); break;
    case Activation::Sigmoid: d = out.array() * (S(1) - out.array()); break;
    case Activation::Softplus: d = S(1) - (-out.array()).exp(); break;
  }
}

/// a'(pre) on the tape (an empty Var for the identity): differentiable wherever a is twice differentiable.
template <class S>
Var<S> derivative(Tape<S>& t, Activation act, Var<S> pre, Var<S> out) {
  switch (act) {
    case Activation::Identity: return {};
    case Activation::Tanh: return S(1) - square(out);
    case Activation::Relu: {
      const Matrix<S> step = (pre.value().array() > S(0)).template cast<S>();
      return t.constant(step);
    }
    case Activation::Elu: return minimum(exp(pre), t.scalar(S(1)));  // 1 for pre > 0, e^pre below
    case Activation::Sigmoid: return out * (S(1) - out);
    case Activation::Softplus: return sigmoid(pre);
  }
  return {};
}

}  // namespace

template <class S>
NnDynamics<S>::NnDynamics(nn::Mlp<S>& net, Index state_dim, Index action_dim, bool residual)
    : net_(net), n_(state_dim), m_(action_dim), residual_(residual) {
  if (state_dim < 1 || action_dim < 1)
    throw Error(fmt::format("NnDynamics: state_dim and action_dim must be positive, got {} and {}", state_dim,
                            action_dim));
  if (net.layers.empty() || net.in() != n_ + m_ || net.out() != n_)
    throw Error(fmt::format("NnDynamics: net must map n + m = {} inputs to n = {} outputs, it maps {} to {}",
                            n_ + m_, n_, net.layers.empty() ? 0 : net.in(), net.layers.empty() ? 0 : net.out()));
  z_.resize(n_ + m_);
  h_.resize(net.layers.size());
  d_.resize(net.layers.size());
  j_.resize(net.layers.size());
}

template <class S>
void NnDynamics<S>::forward(const Eigen::Ref<const Vec>& x, const Eigen::Ref<const Vec>& u, bool jacobian) {
  if (x.size() != n_ || u.size() != m_)
    throw Error(fmt::format("NnDynamics: x must have {} entries and u {}, got {} and {}", n_, m_, x.size(), u.size()));
  z_.head(n_) = x;
  z_.tail(m_) = u;
  const std::size_t layers = net_.layers.size();
  for (std::size_t l = 0; l < layers; ++l) {
    const nn::Linear<S>& layer = net_.layers[l];
    const Vec& in = l == 0 ? z_ : h_[l - 1];
    Vec& h = h_[l];
    h.noalias() = layer.weight.value.transpose() * in;
    if (layer.bias.value.size() != 0) h += layer.bias.value.row(0).transpose();
    const Activation act = l + 1 < layers ? net_.hidden : net_.output;
    if (!jacobian) {
      nn::activate_in_place<S>(act, h);
      continue;
    }
    Vec& d = d_[l];
    d.resize(h.size());
    const Vec pre = h;
    nn::activate_in_place<S>(act, h);
    derivative<S>(act, pre, h, d);
    // d h_l / d z = diag(d) W_l^T (d h_{l-1} / d z)
    if (l == 0) j_[l] = d.asDiagonal() * layer.weight.value.transpose();
    else j_[l].noalias() = d.asDiagonal() * (layer.weight.value.transpose() * j_[l - 1]);
  }
}

template <class S>
void NnDynamics<S>::step(const Eigen::Ref<const Vec>& x, const Eigen::Ref<const Vec>& u, Eigen::Ref<Vec> x_next) {
  forward(x, u, false);
  if (x_next.size() != n_) throw Error(fmt::format("NnDynamics::step: x_next must have {} entries", n_));
  x_next = h_.back();
  if (residual_) x_next += x;
}

template <class S>
void NnDynamics<S>::linearize(const Eigen::Ref<const Vec>& x, const Eigen::Ref<const Vec>& u, Eigen::Ref<Vec> x_next,
                              Eigen::Ref<Matrix<S>> jacobian) {
  forward(x, u, true);
  if (x_next.size() != n_ || jacobian.rows() != n_ || jacobian.cols() != n_ + m_)
    throw Error(fmt::format("NnDynamics::linearize: x_next must have {} entries and the Jacobian be {} x {}", n_, n_,
                            n_ + m_));
  x_next = h_.back();
  jacobian = j_.back();
  if (residual_) {
    x_next += x;
    jacobian.leftCols(n_).diagonal().array() += S(1);
  }
}

template <class S>
typename NnDynamics<S>::Taped NnDynamics<S>::record(Tape<S>& t, Var<S> z, bool with_jacobians) {
  if (z.cols() != n_ + m_)
    throw Error(fmt::format("NnDynamics::record: z must have n + m = {} columns, got {}", n_ + m_, z.cols()));
  const std::size_t layers = net_.layers.size();
  std::vector<Var<S>> weights, derivs;
  Var<S> h = z;
  for (std::size_t l = 0; l < layers; ++l) {
    nn::Linear<S>& layer = net_.layers[l];
    const Var<S> w = t.param(layer.weight);
    const Var<S> pre = layer.bias.value.size() != 0 ? affine(h, w, t.param(layer.bias)) : matmul(h, w);
    const Activation act = l + 1 < layers ? net_.hidden : net_.output;
    h = nn::activate(act, pre);
    weights.push_back(w);
    if (with_jacobians) derivs.push_back(derivative(t, act, pre, h));
  }
  Taped out;
  out.next = residual_ ? h + slice(z, 0, 0, z.rows(), n_) : h;
  if (!with_jacobians) return out;
  Var<S> eye;
  if (residual_) eye = t.constant(Matrix<S>::Identity(n_ + m_, n_));  // d x / d [x u], transposed
  for (Index i = 0; i < z.rows(); ++i) {
    // J^T = W_1 diag(d_1) W_2 diag(d_2) ... (rows: the inputs), each diag(d) a broadcast row scaling columns.
    Var<S> j = weights[0];
    for (std::size_t l = 0; l < layers; ++l) {
      if (l > 0) j = matmul(j, weights[l]);
      if (derivs[l].valid()) j = j * slice(derivs[l], i, 0, 1, derivs[l].cols());
    }
    out.jacobians.push_back(residual_ ? j + eye : j);
  }
  return out;
}

template class NnDynamics<float>;
template class NnDynamics<double>;

}  // namespace koop::il
