// Rule table: products, transposes and diagonal ops.

#include "koop/tape/ops_detail.hpp"

namespace koop {

using detail::Shape;
using detail::shape;
using detail::square_shape;

template <class S>
Var<S> matmul(Var<S> a, Var<S> b) {
  OpBuilder<S> t = detail::builder_of(a, b, "matmul");
  Shape sa = shape(t, a, "matmul"), sb = shape(t, b, "matmul");
  if (sa.cols != sb.rows)
    throw Error(fmt::format("matmul: shapes {}x{} and {}x{} do not match (inner {} vs {})", sa.rows, sa.cols, sb.rows,
                            sb.cols, sa.cols, sb.rows));
  Var<S> y = t.make("matmul", sa.rows, sb.cols, {a, b});
  product_into(t.out(y), t.val(a), t.val(b));
  return t.rule(y, [a, b, y](OpBuilder<S>& t) {
    if (t.needs(a)) detail::add_product_adj(t, a, t.adj(y), t.val(b).transpose());
    if (t.needs(b)) detail::add_product_adj(t, b, t.val(a).transpose(), t.adj(y));
  });
}

namespace {
/// The node of x W + b for affine() and affine_tanh(), its value formed, no rule yet.
template <class S>
Var<S> affine_node(OpBuilder<S>& t, const char* op, Var<S> x, Var<S> w, Var<S> b) {
  Shape sx = shape(t, x, op), sw = shape(t, w, op), sb = shape(t, b, op);
  if (sx.cols != sw.rows || sb.rows != 1 || sb.cols != sw.cols)
    throw Error(fmt::format("{}: x {}x{}, W {}x{}, b {}x{}: need x N x in, W in x out, b 1 x out", op, sx.rows,
                            sx.cols, sw.rows, sw.cols, sb.rows, sb.cols));
  Var<S> y = t.make(op, sx.rows, sw.cols, {x, w, b});
  MatMap<S> out = t.out(y);
  product_into(out, t.val(x), t.val(w));
  out.rowwise() += t.val(b).row(0);
  return y;
}
}  // namespace

template <class S>
Var<S> affine(Var<S> x, Var<S> w, Var<S> b) {
  OpBuilder<S> t = detail::builder_of(x, w, "affine");
  Var<S> y = affine_node(t, "affine", x, w, b);
  return t.rule(y, [x, w, b, y](OpBuilder<S>& t) {
    if (t.needs(x)) detail::add_product_adj(t, x, t.adj(y), t.val(w).transpose());
    if (t.needs(w)) detail::add_product_adj(t, w, t.val(x).transpose(), t.adj(y));
    if (t.needs(b)) t.add_adj(b, t.adj(y).colwise().sum());
  });
}

template <class S>
Var<S> affine_tanh(Var<S> x, Var<S> w, Var<S> b) {
  OpBuilder<S> t = detail::builder_of(x, w, "affine_tanh");
  Var<S> y = affine_node(t, "affine_tanh", x, w, b);
  t.out(y).array() = t.val(y).array().tanh();
  return t.rule(y, [x, w, b, y](OpBuilder<S>& t) {
    MatMap<S> g(t.scratch(y.rows() * y.cols()), y.rows(), y.cols());  // the adjoint of x W + b, as tanh's rule
    g.array() = t.adj(y).array() * (S(1) - t.val(y).array().square());
    if (t.needs(x)) detail::add_product_adj(t, x, g, t.val(w).transpose());
    if (t.needs(w)) detail::add_product_adj(t, w, t.val(x).transpose(), g);
    if (t.needs(b)) t.add_adj(b, g.colwise().sum());
  });
}

template <class S>
Var<S> transpose(Var<S> x) {
  OpBuilder<S> t(x);
  Shape s = shape(t, x, "transpose");
  Var<S> y = t.make("transpose", s.cols, s.rows, {x});
  t.out(y) = t.val(x).transpose();
  return t.rule(y, [x, y](OpBuilder<S>& t) { t.add_adj(x, t.adj(y).transpose()); });
}

template <class S>
Var<S> symmetrize(Var<S> m) {
  OpBuilder<S> t(m);
  Shape s = square_shape(t, m, "symmetrize");
  Var<S> y = t.make("symmetrize", s.rows, s.cols, {m});
  t.out(y) = S(0.5) * (t.val(m) + t.val(m).transpose());
  return t.rule(y, [m, y](OpBuilder<S>& t) { t.adj(m) += S(0.5) * (t.adj(y) + t.adj(y).transpose()); });
}

template <class S>
Var<S> diag(Var<S> v) {
  OpBuilder<S> t(v);
  Shape s = shape(t, v, "diag");
  if (s.rows != 1 && s.cols != 1) throw Error(fmt::format("diag: input is {}x{}, not a vector", s.rows, s.cols));
  Index k = s.rows * s.cols;
  Var<S> y = t.make("diag", k, k, {v});
  MatMap<S> out = t.out(y);
  out.setZero();
  out.diagonal() = t.val(v).reshaped();
  return t.rule(y, [v, y](OpBuilder<S>& t) { t.adj(v).reshaped() += t.adj(y).diagonal(); });
}

template <class S>
Var<S> diag_part(Var<S> m) {
  OpBuilder<S> t(m);
  Shape s = square_shape(t, m, "diag_part");
  Var<S> y = t.make("diag_part", s.rows, 1, {m});
  t.out(y) = t.val(m).diagonal();
  return t.rule(y, [m, y](OpBuilder<S>& t) { t.adj(m).diagonal() += t.adj(y).col(0); });
}

#define KOOP_LINALG(S)                                 \
  template Var<S> matmul(Var<S>, Var<S>);              \
  template Var<S> affine(Var<S>, Var<S>, Var<S>);      \
  template Var<S> affine_tanh(Var<S>, Var<S>, Var<S>); \
  template Var<S> transpose(Var<S>);                   \
  template Var<S> symmetrize(Var<S>);                  \
  template Var<S> diag(Var<S>);                        \
  template Var<S> diag_part(Var<S>);
KOOP_LINALG(float)
KOOP_LINALG(double)

}  // namespace koop
