// Rule table: Gaussian log-density and entropy, mean squared error.

#include <numbers>

#include "koop/tape/ops_detail.hpp"

namespace koop {

using detail::add_reduced;
using detail::broadcast;
using detail::Shape;
using detail::shape;

template <class S>
Var<S> gaussian_log_prob(Var<S> x, Var<S> mean, Var<S> log_std) {
  const char* op = "gaussian_log_prob";
  OpBuilder<S> t = detail::builder_of(x, mean, op);
  Shape sx = shape(t, x, op), sm = shape(t, mean, op), sl = shape(t, log_std, op);
  if (sx.rows != sm.rows || sx.cols != sm.cols || sl.cols != sx.cols || (sl.rows != 1 && sl.rows != sx.rows))
    throw Error(fmt::format("{}: x {}x{}, mean {}x{}, log_std {}x{}: need x and mean N x m, log_std 1 x m or N x m",
                            op, sx.rows, sx.cols, sm.rows, sm.cols, sl.rows, sl.cols));
  Var<S> y = t.make(op, sx.rows, 1, {x, mean, log_std});
  const S half_log_2pi = S(0.5) * std::log(S(2) * std::numbers::pi_v<S>);
  broadcast<S>(t.val(log_std), sx.rows, sx.cols, [&](const auto& L) {
    auto z = (t.val(x).array() - t.val(mean).array()) / L.exp();
    t.out(y) = (S(-0.5) * z.square() - L - half_log_2pi).rowwise().sum().matrix();
  });
  return t.rule(y, [x, mean, log_std, y](OpBuilder<S>& t) {
    const Index n = t.val(x).rows(), m = t.val(x).cols();
    broadcast<S>(t.val(log_std), n, m, [&](const auto& L) {
      auto g = t.adj(y).col(0).array().replicate(1, m);
      auto z = (t.val(x).array() - t.val(mean).array()) / L.exp();
      if (t.needs(x)) t.add_adj(x, (-g * z / L.exp()).matrix());
      if (t.needs(mean)) t.add_adj(mean, (g * z / L.exp()).matrix());
      if (t.needs(log_std)) add_reduced(t, log_std, g * (z.square() - S(1)));
    });
  });
}

template <class S>
Var<S> gaussian_entropy(Var<S> log_std) {
  OpBuilder<S> t(log_std);
  Shape s = shape(t, log_std, "gaussian_entropy");
  Var<S> y = t.make("gaussian_entropy", s.rows, 1, {log_std});
  const S per_dim = S(0.5) * (S(1) + std::log(S(2) * std::numbers::pi_v<S>));
  t.out(y) = (t.val(log_std).rowwise().sum().array() + per_dim * static_cast<S>(s.cols)).matrix();
  return t.rule(y, [log_std, y](OpBuilder<S>& t) { t.adj(log_std).colwise() += t.adj(y).col(0); });
}

template <class S>
Var<S> mse(Var<S> a, Var<S> b) {
  OpBuilder<S> t = detail::builder_of(a, b, "mse");
  const Shape sa = shape(t, a, "mse"), sb = shape(t, b, "mse");
  const Shape s = detail::broadcast_shape("mse", sa, sb);
  // One side may stretch to the other (a target row for every sample); both stretching is an outer difference, which
  // is what a prediction N x 1 against a target 1 x N gives: a plausible number that is not the loss.
  detail::check_one_stretches("mse", sa, sb, s);
  Var<S> y = t.make("mse", 1, 1, {a, b});
  const S inv = S(1) / static_cast<S>(s.rows * s.cols);
  broadcast<S>(t.val(a), s.rows, s.cols, [&](const auto& A) {
    broadcast<S>(t.val(b), s.rows, s.cols, [&](const auto& B) { t.out(y)(0, 0) = (A - B).square().sum() * inv; });
  });
  return t.rule(y, [a, b, y, s, inv](OpBuilder<S>& t) {
    const S g = S(2) * inv * t.adj(y)(0, 0);
    broadcast<S>(t.val(a), s.rows, s.cols, [&](const auto& A) {
      broadcast<S>(t.val(b), s.rows, s.cols, [&](const auto& B) {
        if (t.needs(a)) add_reduced(t, a, g * (A - B));
        if (t.needs(b)) add_reduced(t, b, -g * (A - B));
      });
    });
  });
}

#define KOOP_LOSS(S)                                           \
  template Var<S> gaussian_log_prob(Var<S>, Var<S>, Var<S>);   \
  template Var<S> gaussian_entropy(Var<S>);                    \
  template Var<S> mse(Var<S>, Var<S>);
KOOP_LOSS(float)
KOOP_LOSS(double)

}  // namespace koop
