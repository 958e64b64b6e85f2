#include "koop/nn/linear.hpp"

#include <cmath>

#include <fmt/format.h>

#include "koop/core/simd.hpp"

namespace koop::nn {

template <class S>
Linear<S>::Linear(const std::string& name, const Def& def, Rng& rng) {
  if (def.in <= 0 || def.out <= 0) throw Error(fmt::format("{}: layer sizes {} -> {} must be positive", name, def.in, def.out));
  Matrix<S> w;
  Matrix<S> b = Matrix<S>::Zero(1, def.out);
  switch (def.init) {
    case Init::Orthogonal: w = orthogonal<S>(def.in, def.out, def.gain, rng); break;
    case Init::Xavier: w = xavier_uniform<S>(def.in, def.out, def.gain, rng); break;
    case Init::Uniform: {
      const double a = 1.0 / std::sqrt(static_cast<double>(def.in));
      w = rng.uniform_matrix<S>(def.in, def.out, -a, a);
      b = rng.uniform_matrix<S>(1, def.out, -a, a);
      break;
    }
  }
  weight = Param<S>(name + ".weight", std::move(w));
  if (def.bias) bias = Param<S>(name + ".bias", std::move(b));
}

template <class S>
Var<S> Linear<S>::operator()(Tape<S>& t, Var<S> x) {
  if (bias.value.size() == 0) return matmul(x, t.param(weight));
  return affine(x, t.param(weight), t.param(bias));
}

template <class S>
void Linear<S>::infer(const Eigen::Ref<const Matrix<S>>& x, Eigen::Ref<Matrix<S>> y) const {
  if (x.rows() == 1 && y.rows() == 1 && x.cols() == in() && y.cols() == out() && x.innerStride() == 1 &&
      y.innerStride() == 1 && x.outerStride() == 1 && y.outerStride() == 1) {
    return infer_one(x.data(), y.data());
  }
  y.noalias() = x * weight.value;
  if (bias.value.size() != 0) y.rowwise() += bias.value.row(0);
}

// Eigen's transposed matrix-vector product reads several columns of W side by side; at [256, 256] that costs about
// 1.5x the time of reading W once from L2, where one column after another (one stream) runs at that read time.
// Below 256 inputs Eigen's is as fast or faster.
template <class S>
void Linear<S>::infer_one(const S* x, S* y) const {
  const Index n = in(), m = out();
  const S* w = weight.value.data();
  const S* b = bias.value.size() != 0 ? bias.value.data() : nullptr;
  if (n < 256) {
    using Vec = Eigen::Map<Eigen::Matrix<S, Eigen::Dynamic, 1>>;
    using ConstVec = Eigen::Map<const Eigen::Matrix<S, Eigen::Dynamic, 1>>;
    Vec yv(y, m);
    yv.noalias() = weight.value.transpose() * ConstVec(x, n);
    if (b) yv += ConstVec(b, m);
    return;
  }
  for (Index j = 0; j < m; ++j) {
    const S* col = w + j * n;
    S sum = 0;
    Index i = 0;
#if KOOP_HAVE_VECTOR_TYPES
    using V = simd::Vec<S>;
    constexpr Index lanes = simd::kLanes<S>;
    V a0 = {}, a1 = {};
    for (; i + 2 * lanes <= n; i += 2 * lanes) {
      a0 += simd::load(col + i) * simd::load(x + i);
      a1 += simd::load(col + i + lanes) * simd::load(x + i + lanes);
    }
    sum = simd::sum<S>(a0 + a1);
#endif
    for (; i < n; ++i) sum += col[i] * x[i];
    y[j] = b ? sum + b[j] : sum;
  }
}

template <class S>
void Linear<S>::collect(ParamList<S>& out) {
  out.push_back(&weight);
  if (bias.value.size() != 0) out.push_back(&bias);
}

template <class S>
Mlp<S>::Mlp(const std::string& name, const Def& def, Rng& rng) : hidden(def.hidden), output(def.output) {
  if (def.widths.size() < 2) throw Error(fmt::format("{}: an MLP needs at least an input and an output width", name));
  layers.reserve(def.widths.size() - 1);
  for (std::size_t l = 0; l + 1 < def.widths.size(); ++l) {
    const bool last = l + 2 == def.widths.size();
    typename Linear<S>::Def ld{def.widths[l], def.widths[l + 1], def.init, last ? def.output_gain : def.hidden_gain, true};
    layers.emplace_back(fmt::format("{}.{}", name, l), ld, rng);
  }
}

template <class S>
Var<S> Mlp<S>::operator()(Tape<S>& t, Var<S> x) {
  for (std::size_t l = 0; l < layers.size(); ++l) {
    const Activation a = l + 1 < layers.size() ? hidden : output;
    Linear<S>& layer = layers[l];
    if (a == Activation::Tanh && layer.bias.value.size() != 0)  // one node for the layer and its tanh
      x = affine_tanh(x, t.param(layer.weight), t.param(layer.bias));
    else
      x = activate(a, layer(t, x));
  }
  return x;
}

template <class S>
const Matrix<S>& Mlp<S>::infer(const Eigen::Ref<const Matrix<S>>& x, Workspace& ws) const {
  if (x.cols() != in())
    throw Error(fmt::format("mlp: input has {} columns, the network takes {}", x.cols(), in()));
  ws.h.resize(layers.size());
  for (std::size_t l = 0; l < layers.size(); ++l) {
    Matrix<S>& h = ws.h[l];
    if (h.rows() != x.rows() || h.cols() != layers[l].out()) h.resize(x.rows(), layers[l].out());
    if (l == 0) layers[l].infer(x, h);
    else layers[l].infer(ws.h[l - 1], h);
    activate_in_place<S>(l + 1 < layers.size() ? hidden : output, h);
  }
  return ws.h.back();
}

template <class S>
void Mlp<S>::collect(ParamList<S>& out) {
  for (Linear<S>& l : layers) l.collect(out);
}

template class Linear<float>;
template class Linear<double>;
template class Mlp<float>;
template class Mlp<double>;

}  // namespace koop::nn
