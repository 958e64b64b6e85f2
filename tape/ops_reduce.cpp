// Rule table: reductions, concatenation and slicing.

#include "koop/tape/ops_detail.hpp"

namespace koop {

using detail::Shape;
using detail::shape;

template <class S>
Var<S> sum(Var<S> x) {
  OpBuilder<S> t(x);
  shape(t, x, "sum");
  Var<S> y = t.make("sum", 1, 1, {x});
  t.out(y)(0, 0) = t.val(x).sum();
  return t.rule(y, [x, y](OpBuilder<S>& t) { t.add_adj(x, Matrix<S>::Constant(t.val(x).rows(), t.val(x).cols(), t.adj(y)(0, 0))); });
}

template <class S>
Var<S> sum(Var<S> x, Dim d) {
  OpBuilder<S> t(x);
  Shape s = shape(t, x, "sum");
  if (d == Dim::Rows) {
    Var<S> y = t.make("sum_rows", 1, s.cols, {x});
    t.out(y) = t.val(x).colwise().sum();
    return t.rule(y, [x, y](OpBuilder<S>& t) { t.add_adj(x, t.adj(y).row(0).replicate(t.val(x).rows(), 1)); });
  }
  Var<S> y = t.make("sum_cols", s.rows, 1, {x});
  t.out(y) = t.val(x).rowwise().sum();
  return t.rule(y, [x, y](OpBuilder<S>& t) { t.add_adj(x, t.adj(y).col(0).replicate(1, t.val(x).cols())); });
}

template <class S>
Var<S> mean(Var<S> x) {
  OpBuilder<S> t(x);
  Shape s = shape(t, x, "mean");
  Var<S> y = t.make("mean", 1, 1, {x});
  t.out(y)(0, 0) = t.val(x).mean();
  S inv = S(1) / static_cast<S>(s.rows * s.cols);
  return t.rule(y, [x, y, inv](OpBuilder<S>& t) {
    t.add_adj(x, Matrix<S>::Constant(t.val(x).rows(), t.val(x).cols(), inv * t.adj(y)(0, 0)));
  });
}

template <class S>
Var<S> mean(Var<S> x, Dim d) {
  OpBuilder<S> t(x);
  Shape s = shape(t, x, "mean");
  if (d == Dim::Rows) {
    Var<S> y = t.make("mean_rows", 1, s.cols, {x});
    t.out(y) = t.val(x).colwise().mean();
    S inv = S(1) / static_cast<S>(s.rows);
    return t.rule(y, [x, y, inv](OpBuilder<S>& t) {
      t.add_adj(x, inv * t.adj(y).row(0).replicate(t.val(x).rows(), 1));
    });
  }
  Var<S> y = t.make("mean_cols", s.rows, 1, {x});
  t.out(y) = t.val(x).rowwise().mean();
  S inv = S(1) / static_cast<S>(s.cols);
  return t.rule(y, [x, y, inv](OpBuilder<S>& t) {
    t.add_adj(x, inv * t.adj(y).col(0).replicate(1, t.val(x).cols()));
  });
}

namespace {

template <class S>
Var<S> concat_parts(std::span<const Var<S>> parts, Dim d) {
  if (parts.empty()) throw Error("concat: no parts given");
  OpBuilder<S> t(parts[0]);
  const bool rows = d == Dim::Rows;
  Shape first = shape(t, parts[0], "concat");
  Index total = 0;
  for (const Var<S>& p : parts) {
    Shape s = shape(t, p, "concat");
    if ((rows ? s.cols : s.rows) != (rows ? first.cols : first.rows))
      throw Error(fmt::format("concat: part {}x{} does not fit part {}x{} along {}", s.rows, s.cols, first.rows,
                              first.cols, rows ? "rows" : "cols"));
    total += rows ? s.rows : s.cols;
  }
  Var<S> y = t.make("concat", rows ? total : first.rows, rows ? first.cols : total, parts);
  MatMap<S> out = t.out(y);
  Index at = 0;
  for (const Var<S>& p : parts) {
    ConstMatMap<S> v = t.val(p);
    if (rows) out.middleRows(at, v.rows()) = v;
    else out.middleCols(at, v.cols()) = v;
    at += rows ? v.rows() : v.cols();
  }
  auto n = static_cast<std::uint32_t>(parts.size());
  return t.rule(y, [y, n, rows](OpBuilder<S>& t) {
    Index at = 0;
    for (std::uint32_t i = 0; i < n; ++i) {
      Var<S> p = t.input(y, i);
      Index len = rows ? t.val(p).rows() : t.val(p).cols();
      if (t.needs(p)) {
        if (rows) t.adj(p) += t.adj(y).middleRows(at, len);
        else t.adj(p) += t.adj(y).middleCols(at, len);
      }
      at += len;
    }
  });
}

}  // namespace

template <class S>
Var<S> concat(const std::vector<Var<S>>& parts, Dim d) {
  return concat_parts<S>(std::span<const Var<S>>(parts.data(), parts.size()), d);
}

template <class S>
Var<S> concat(std::initializer_list<Var<S>> parts, Dim d) {
  return concat_parts<S>(std::span<const Var<S>>(parts.begin(), parts.size()), d);
}

template <class S>
Var<S> slice(Var<S> x, Index row, Index col, Index rows, Index cols) {
  OpBuilder<S> t(x);
  Shape s = shape(t, x, "slice");
  if (row < 0 || col < 0 || rows < 0 || cols < 0 || row + rows > s.rows || col + cols > s.cols)
    throw Error(fmt::format("slice: block ({}, {}) of size {}x{} is outside the {}x{} input", row, col, rows, cols,
                            s.rows, s.cols));
  Var<S> y = t.make("slice", rows, cols, {x});
  t.out(y) = t.val(x).block(row, col, rows, cols);
  return t.rule(y, [x, y, row, col](OpBuilder<S>& t) {
    t.adj(x).block(row, col, t.val(y).rows(), t.val(y).cols()) += t.adj(y);
  });
}

template <class S>
Var<S> broadcast_to(Var<S> x, Index rows, Index cols) {
  OpBuilder<S> t(x);
  const Shape s = shape(t, x, "broadcast_to");
  const auto fits = [](Index from, Index to) { return from == to || from == 1; };
  if (rows < 1 || cols < 1 || !fits(s.rows, rows) || !fits(s.cols, cols))
    throw Error(fmt::format("broadcast_to: a {}x{} input does not stretch to {}x{} (each dimension must match or be 1)",
                            s.rows, s.cols, rows, cols));
  Var<S> y = t.make("broadcast_to", rows, cols, {x});
  t.out(y) = t.val(x).replicate(rows / s.rows, cols / s.cols);
  return t.rule(y, [x, y](OpBuilder<S>& t) { detail::add_reduced(t, x, t.adj(y).array()); });
}

#define KOOP_REDUCE(S)                                                   \
  template Var<S> sum(Var<S>);                                           \
  template Var<S> sum(Var<S>, Dim);                                      \
  template Var<S> mean(Var<S>);                                          \
  template Var<S> mean(Var<S>, Dim);                                     \
  template Var<S> concat(const std::vector<Var<S>>&, Dim);               \
  template Var<S> concat(std::initializer_list<Var<S>>, Dim);            \
  template Var<S> slice(Var<S>, Index, Index, Index, Index);            \
  template Var<S> broadcast_to(Var<S>, Index, Index);
KOOP_REDUCE(float)
KOOP_REDUCE(double)

}  // namespace koop
