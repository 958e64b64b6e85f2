#pragma once
// Helpers shared by the rule table (ops_*.cpp): shape checks, broadcasting views and the unary-op template.
// Internal to tape/: only its ops_*.cpp include it; installed with the folder's headers, but not part of the API.

#include <fmt/format.h>

#include "koop/tape/op_builder.hpp"
#include "koop/tape/ops.hpp"
#include "koop/tape/products.hpp"

namespace koop::detail {

struct Shape {
  Index rows, cols;
};

/// Shape of x, checking that x is a live handle; `op` names the caller in errors.
template <class S>
Shape shape(const OpBuilder<S>& t, Var<S> x, const char* op) {
  t.check(x, op);
  ConstMatMap<S> v = t.val(x);
  return {v.rows(), v.cols()};
}

/// Shape of m, checking that it is square; `op` names the caller in errors.
template <class S>
Shape square_shape(const OpBuilder<S>& t, Var<S> m, const char* op) {
  Shape s = shape(t, m, op);
  if (s.rows != s.cols) throw Error(fmt::format("{}: matrix is {}x{}, not square", op, s.rows, s.cols));
  return s;
}

/// The builder of the tape both operands live on (throws if they are on different tapes or empty).
template <class S>
OpBuilder<S> builder_of(Var<S> a, Var<S> b, const char* op) {
  OpBuilder<S> t(a);
  t.check(b, op);
  return t;
}

/// Result shape of broadcasting a with b; throws naming op and both shapes.
inline Shape broadcast_shape(const char* op, Shape a, Shape b) {
  auto dim = [&](Index x, Index y) {
    if (x == y || y == 1) return x;
    if (x == 1) return y;
    throw Error(fmt::format("{}: shapes {}x{} and {}x{} do not broadcast", op, a.rows, a.cols, b.rows, b.cols));
  };
  return {dim(a.rows, b.rows), dim(a.cols, b.cols)};
}

/// Throws, naming op, when neither a nor b already has the broadcast shape s (an outer sum, product or difference).
inline void check_one_stretches(const char* op, Shape a, Shape b, Shape s) {
  const auto same = [](Shape x, Shape y) { return x.rows == y.rows && x.cols == y.cols; };
  if (same(a, s) || same(b, s)) return;
  throw Error(fmt::format("{}: a is {}x{} and b {}x{}: both would stretch to {}x{}; give them one shape, or one a row "
                          "or column of the other (broadcast_to makes an outer one explicit)",
                          op, a.rows, a.cols, b.rows, b.cols, s.rows, s.cols));
}

/// Calls f with x as an array expression broadcast to rows x cols.
template <class S, class F>
void broadcast(ConstMatMap<S> x, Index rows, Index cols, F&& f) {
  if (x.rows() == rows && x.cols() == cols)
    f(x.array());
  else
    f(x.replicate(rows / x.rows(), cols / x.cols()).array());
}

/// Calls f(A, B) with a and b as array expressions broadcast to the shape of y.
template <class S, class F>
void broadcast2(const OpBuilder<S>& t, Var<S> a, Var<S> b, Var<S> y, F&& f) {
  const Index r = t.val(y).rows(), c = t.val(y).cols();
  broadcast<S>(t.val(a), r, c, [&](const auto& A) { broadcast<S>(t.val(b), r, c, [&](const auto& B) { f(A, B); }); });
}

/// Adds e to x's adjoint, summed over the axes along which x was broadcast to e's shape.
template <class S, class E>
void add_reduced(const OpBuilder<S>& t, Var<S> x, const E& e) {
  const Index rows = t.val(x).rows(), cols = t.val(x).cols();
  if (rows == e.rows() && cols == e.cols())
    t.add_adj(x, e.matrix());
  else if (rows == 1 && cols == e.cols())
    t.add_adj(x, e.colwise().sum().matrix());
  else if (cols == 1 && rows == e.rows())
    t.add_adj(x, e.rowwise().sum().matrix());
  else
    t.adj(x)(0, 0) += e.sum();
}

/// Adds a b to x's adjoint, by coefficient_product()'s choice of product.
template <class S, class A, class B>
void add_product_adj(const OpBuilder<S>& t, Var<S> x, const A& a, const B& b) {
  if (coefficient_product(a, b.cols()))
    t.add_adj(x, a.lazyProduct(b));
  else
    t.add_adj(x, a * b);
}

/// A constant array expression with the shape of x.
template <class S, class X>
auto filled_like(const X& x, S v) {
  return Eigen::Array<S, Eigen::Dynamic, Eigen::Dynamic>::Constant(x.rows(), x.cols(), v);
}

/// An elementwise op: value f(X) and derivative d(X, Y) as Eigen array expressions of the input X and output Y.
template <class S, class F, class D>
Var<S> unary(const char* op, Var<S> x, F f, D d) {
  OpBuilder<S> t(x);
  Shape s = shape(t, x, op);
  Var<S> y = t.make(op, s.rows, s.cols, {x});
  t.out(y).array() = f(t.val(x).array());
  return t.rule(y, [x, y, d](OpBuilder<S>& t) {
    t.add_adj(x, (t.adj(y).array() * d(t.val(x).array(), t.val(y).array())).matrix());
  });
}

}  // namespace koop::detail
