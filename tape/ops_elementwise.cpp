// Rule table: elementwise ops. Each op is its value and a closure adding the local partials.

#include <cmath>

#include "koop/tape/ops_detail.hpp"

namespace koop {

using detail::add_reduced;
using detail::broadcast2;
using detail::filled_like;
using detail::unary;

namespace {

/// Records a binary elementwise node with the broadcast shape of a and b; refuses both stretching.
template <class S>
Var<S> binary_node(const char* op, Var<S> a, Var<S> b) {
  OpBuilder<S> t = detail::builder_of(a, b, op);
  const detail::Shape sa = detail::shape(t, a, op), sb = detail::shape(t, b, op);
  const detail::Shape s = detail::broadcast_shape(op, sa, sb);
  detail::check_one_stretches(op, sa, sb, s);
  return t.make(op, s.rows, s.cols, {a, b});
}

}  // namespace

// ----- binary -----

template <class S>
Var<S> add(Var<S> a, Var<S> b) {
  Var<S> y = binary_node("add", a, b);
  OpBuilder<S> t(y);
  broadcast2(t, a, b, y, [&](const auto& A, const auto& B) { t.out(y).array() = A + B; });
  return t.rule(y, [a, b, y](OpBuilder<S>& t) {
    if (t.needs(a)) add_reduced(t, a, t.adj(y).array());
    if (t.needs(b)) add_reduced(t, b, t.adj(y).array());
  });
}

template <class S>
Var<S> sub(Var<S> a, Var<S> b) {
  Var<S> y = binary_node("sub", a, b);
  OpBuilder<S> t(y);
  broadcast2(t, a, b, y, [&](const auto& A, const auto& B) { t.out(y).array() = A - B; });
  return t.rule(y, [a, b, y](OpBuilder<S>& t) {
    if (t.needs(a)) add_reduced(t, a, t.adj(y).array());
    if (t.needs(b)) add_reduced(t, b, -t.adj(y).array());
  });
}

template <class S>
Var<S> mul(Var<S> a, Var<S> b) {
  Var<S> y = binary_node("mul", a, b);
  OpBuilder<S> t(y);
  broadcast2(t, a, b, y, [&](const auto& A, const auto& B) { t.out(y).array() = A * B; });
  return t.rule(y, [a, b, y](OpBuilder<S>& t) {
    broadcast2(t, a, b, y, [&](const auto& A, const auto& B) {
      if (t.needs(a)) add_reduced(t, a, t.adj(y).array() * B);
      if (t.needs(b)) add_reduced(t, b, t.adj(y).array() * A);
    });
  });
}

template <class S>
Var<S> div(Var<S> a, Var<S> b) {
  Var<S> y = binary_node("div", a, b);
  OpBuilder<S> t(y);
  broadcast2(t, a, b, y, [&](const auto& A, const auto& B) { t.out(y).array() = A / B; });
  return t.rule(y, [a, b, y](OpBuilder<S>& t) {
    broadcast2(t, a, b, y, [&](const auto&, const auto& B) {
      if (t.needs(a)) add_reduced(t, a, t.adj(y).array() / B);
      if (t.needs(b)) add_reduced(t, b, -t.adj(y).array() * t.val(y).array() / B);
    });
  });
}

template <class S>
Var<S> sub(Same<S> s, Var<S> x) {
  return unary("rsub", x, [s](const auto& X) { return s - X; },
               [](const auto& X, const auto&) { return filled_like(X, S(-1)); });
}

template <class S>
Var<S> div(Same<S> s, Var<S> x) {
  // d(s / x)/dx = -s / x^2 = -y / x
  return unary("rdiv", x, [s](const auto& X) { return s / X; }, [](const auto& X, const auto& Y) { return -Y / X; });
}

template <class S>
Var<S> minimum(Var<S> a, Var<S> b) {
  Var<S> y = binary_node("minimum", a, b);
  OpBuilder<S> t(y);
  broadcast2(t, a, b, y, [&](const auto& A, const auto& B) { t.out(y).array() = A.min(B); });
  return t.rule(y, [a, b, y](OpBuilder<S>& t) {
    broadcast2(t, a, b, y, [&](const auto& A, const auto& B) {
      if (t.needs(a)) add_reduced(t, a, t.adj(y).array() * (A <= B).template cast<S>());
      if (t.needs(b)) add_reduced(t, b, t.adj(y).array() * (A > B).template cast<S>());
    });
  });
}

template <class S>
Var<S> maximum(Var<S> a, Var<S> b) {
  Var<S> y = binary_node("maximum", a, b);
  OpBuilder<S> t(y);
  broadcast2(t, a, b, y, [&](const auto& A, const auto& B) { t.out(y).array() = A.max(B); });
  return t.rule(y, [a, b, y](OpBuilder<S>& t) {
    broadcast2(t, a, b, y, [&](const auto& A, const auto& B) {
      if (t.needs(a)) add_reduced(t, a, t.adj(y).array() * (A >= B).template cast<S>());
      if (t.needs(b)) add_reduced(t, b, t.adj(y).array() * (A < B).template cast<S>());
    });
  });
}

// ----- unary: value f(X), derivative d(X, Y) -----

template <class S>
Var<S> scale(Var<S> x, Same<S> s) {
  return unary("scale", x, [s](const auto& X) { return X * s; }, [s](const auto& X, const auto&) { return filled_like(X, s); });
}
template <class S>
Var<S> shift(Var<S> x, Same<S> s) {
  return unary("shift", x, [s](const auto& X) { return X + s; }, [](const auto& X, const auto&) { return filled_like(X, S(1)); });
}
template <class S>
Var<S> neg(Var<S> x) {
  return unary("neg", x, [](const auto& X) { return -X; }, [](const auto& X, const auto&) { return filled_like(X, S(-1)); });
}
template <class S>
Var<S> exp(Var<S> x) {
  return unary("exp", x, [](const auto& X) { return X.exp(); }, [](const auto&, const auto& Y) { return Y; });
}
template <class S>
Var<S> log(Var<S> x) {
  return unary("log", x, [](const auto& X) { return X.log(); }, [](const auto& X, const auto&) { return X.inverse(); });
}
template <class S>
Var<S> tanh(Var<S> x) {
  return unary("tanh", x, [](const auto& X) { return X.tanh(); }, [](const auto&, const auto& Y) { return S(1) - Y.square(); });
}
template <class S>
Var<S> sin(Var<S> x) {
  return unary("sin", x, [](const auto& X) { return X.sin(); }, [](const auto& X, const auto&) { return X.cos(); });
}
template <class S>
Var<S> cos(Var<S> x) {
  return unary("cos", x, [](const auto& X) { return X.cos(); }, [](const auto& X, const auto&) { return -X.sin(); });
}
template <class S>
Var<S> relu(Var<S> x) {
  // select, not a cast of the comparison: Eigen vectorises the one and not the other (8x on a 256 x 256 batch).
  return unary("relu", x, [](const auto& X) { return X.max(S(0)); },
               [](const auto& X, const auto&) { return (X > S(0)).select(filled_like(X, S(1)), S(0)); });
}
template <class S>
Var<S> elu(Var<S> x, Same<S> alpha) {
  return unary("elu", x, [alpha](const auto& X) { return (X > S(0)).select(X, alpha * (X.exp() - S(1))); },
               [alpha](const auto& X, const auto& Y) { return (X > S(0)).select(filled_like(X, S(1)), Y + alpha); });
}
template <class S>
Var<S> sigmoid(Var<S> x) {
  return unary("sigmoid", x, [](const auto& X) { return S(1) / (S(1) + (-X).exp()); },
               [](const auto&, const auto& Y) { return Y * (S(1) - Y); });
}
template <class S>
Var<S> softplus(Var<S> x) {
  // max(x, 0) + log1p(e^-|x|) never overflows; the derivative is the sigmoid.
  return unary("softplus", x, [](const auto& X) { return X.max(S(0)) + (-X.abs()).exp().log1p(); },
               [](const auto& X, const auto&) { return S(1) / (S(1) + (-X).exp()); });
}
template <class S>
Var<S> square(Var<S> x) {
  return unary("square", x, [](const auto& X) { return X.square(); }, [](const auto& X, const auto&) { return S(2) * X; });
}
template <class S>
Var<S> sqrt(Var<S> x) {
  return unary("sqrt", x, [](const auto& X) { return X.sqrt(); }, [](const auto&, const auto& Y) { return S(0.5) / Y; });
}
template <class S>
Var<S> abs(Var<S> x) {
  return unary("abs", x, [](const auto& X) { return X.abs(); }, [](const auto& X, const auto&) { return X.sign(); });
}
template <class S>
Var<S> pow(Var<S> x, Same<S> p) {
  return unary("pow", x, [p](const auto& X) { return X.pow(p); },
               [p](const auto& X, const auto&) { return p * X.pow(p - S(1)); });
}
template <class S>
Var<S> clamp(Var<S> x, Same<S> lo, Same<S> hi) {
  if (!(lo <= hi)) throw Error(fmt::format("clamp: lower bound {} is above upper bound {}", lo, hi));
  return unary("clamp", x, [lo, hi](const auto& X) { return X.max(lo).min(hi); },
               [lo, hi](const auto& X, const auto&) { return ((X >= lo) && (X <= hi)).template cast<S>(); });
}

template <class S>
Var<S> detach(Var<S> x) {
  OpBuilder<S> t(x);
  detail::Shape s = detail::shape(t, x, "detach");
  Var<S> y = t.make("detach", s.rows, s.cols, {});  // no inputs: nothing flows back
  t.out(y) = t.val(x);
  return t.done(y);
}

#define KOOP_ELEMENTWISE(S)                                   \
  template Var<S> add(Var<S>, Var<S>);                        \
  template Var<S> sub(Var<S>, Var<S>);                        \
  template Var<S> mul(Var<S>, Var<S>);                        \
  template Var<S> div(Var<S>, Var<S>);                        \
  template Var<S> sub(Same<S>, Var<S>);                       \
  template Var<S> div(Same<S>, Var<S>);                       \
  template Var<S> minimum(Var<S>, Var<S>);                    \
  template Var<S> maximum(Var<S>, Var<S>);                    \
  template Var<S> scale(Var<S>, Same<S>);                     \
  template Var<S> shift(Var<S>, Same<S>);                     \
  template Var<S> neg(Var<S>);                                \
  template Var<S> exp(Var<S>);                                \
  template Var<S> log(Var<S>);                                \
  template Var<S> tanh(Var<S>);                               \
  template Var<S> sin(Var<S>);                                \
  template Var<S> cos(Var<S>);                                \
  template Var<S> relu(Var<S>);                               \
  template Var<S> elu(Var<S>, Same<S>);                       \
  template Var<S> sigmoid(Var<S>);                            \
  template Var<S> softplus(Var<S>);                           \
  template Var<S> square(Var<S>);                             \
  template Var<S> sqrt(Var<S>);                               \
  template Var<S> abs(Var<S>);                                \
  template Var<S> pow(Var<S>, Same<S>);                       \
  template Var<S> clamp(Var<S>, Same<S>, Same<S>);            \
  template Var<S> detach(Var<S>);
KOOP_ELEMENTWISE(float)
KOOP_ELEMENTWISE(double)

}  // namespace koop
