#include "koop/koopman/block_diagonal.hpp"

#include <cmath>

#include <fmt/format.h>

#include "koop/tape/op_builder.hpp"

namespace koop::koopman {

void check_block_layout(const char* what, Index rows, Index cols, Index pairs) {
  if (rows != 2 || pairs < 0 || 2 * pairs > cols)
    throw Error(fmt::format("{}: compact blocks are {}x{} with {} 2x2 blocks; they must be 2 x k with 2 pairs <= k",
                            what, rows, cols, pairs));
}

template <class S>
Var<S> rotation_blocks(Var<S> radius, Var<S> angle) {
  OpBuilder<S> t(radius);
  t.check(radius, "rotation_blocks");
  t.check(angle, "rotation_blocks");
  const Index blocks = radius.cols(), pairs = angle.cols();
  if (radius.rows() != 1 || angle.rows() != 1 || pairs > blocks)
    throw Error(fmt::format("rotation_blocks: radius {}x{} and angle {}x{} must be rows, with no more angles than "
                            "radii",
                            radius.rows(), radius.cols(), angle.rows(), angle.cols()));
  const Index k = pairs + blocks;
  Var<S> y = t.make("rotation_blocks", 2, k, {radius, angle});
  MatMap<S> out = t.out(y);
  const ConstMatMap<S> rho = t.val(radius), th = t.val(angle);
  for (Index j = 0; j < pairs; ++j) {
    const S c = rho(0, j) * std::cos(th(0, j)), s = rho(0, j) * std::sin(th(0, j));
    out(0, 2 * j) = c;
    out(1, 2 * j) = s;
    out(0, 2 * j + 1) = -s;
    out(1, 2 * j + 1) = c;
  }
  for (Index i = pairs; i < blocks; ++i) {
    out(0, pairs + i) = rho(0, i);
    out(1, pairs + i) = S(0);
  }
  return t.rule(y, [radius, angle, y, pairs, blocks](OpBuilder<S>& t) {
    const MatMap<S> g = t.adj(y);
    const ConstMatMap<S> rho = t.val(radius), th = t.val(angle);
    const bool need_rho = t.needs(radius), need_th = t.needs(angle);
    MatMap<S> rho_bar = need_rho ? t.adj(radius) : MatMap<S>(nullptr, 0, 0);
    MatMap<S> th_bar = need_th ? t.adj(angle) : MatMap<S>(nullptr, 0, 0);
    for (Index j = 0; j < pairs; ++j) {
      const S c_bar = g(0, 2 * j) + g(1, 2 * j + 1), s_bar = g(1, 2 * j) - g(0, 2 * j + 1);
      const S cs = std::cos(th(0, j)), sn = std::sin(th(0, j));
      if (need_rho) rho_bar(0, j) += c_bar * cs + s_bar * sn;
      if (need_th) th_bar(0, j) += rho(0, j) * (s_bar * cs - c_bar * sn);
    }
    if (need_rho)
      for (Index i = pairs; i < blocks; ++i) rho_bar(0, i) += g(0, pairs + i);
  });
}

template <class S>
Var<S> block_diagonal(Var<S> blocks, Index pairs) {
  OpBuilder<S> t(blocks);
  t.check(blocks, "block_diagonal");
  check_block_layout("block_diagonal", blocks.rows(), blocks.cols(), pairs);
  const Index k = blocks.cols();
  Var<S> y = t.make("block_diagonal", k, k, {blocks});
  MatMap<S> out = t.out(y);
  const ConstMatMap<S> c = t.val(blocks);
  out.setZero();
  for (Index i = 0; i < 2 * pairs; i += 2) out.block(i, i, 2, 2) = c.middleCols(i, 2);
  for (Index i = 2 * pairs; i < k; ++i) out(i, i) = c(0, i);
  return t.rule(y, [blocks, y, pairs, k](OpBuilder<S>& t) {
    const MatMap<S> g = t.adj(y);
    MatMap<S> c_bar = t.adj(blocks);
    for (Index i = 0; i < 2 * pairs; i += 2) c_bar.middleCols(i, 2) += g.block(i, i, 2, 2);
    for (Index i = 2 * pairs; i < k; ++i) c_bar(0, i) += g(i, i);
  });
}

template <class S>
Matrix<S> block_diagonal_matrix(const Matrix<S>& blocks, Index pairs) {
  check_block_layout("block_diagonal_matrix", blocks.rows(), blocks.cols(), pairs);
  const Index k = blocks.cols();
  Matrix<S> a = Matrix<S>::Zero(k, k);
  for (Index i = 0; i < 2 * pairs; i += 2) a.block(i, i, 2, 2) = blocks.middleCols(i, 2);
  for (Index i = 2 * pairs; i < k; ++i) a(i, i) = blocks(0, i);
  return a;
}

template Var<float> rotation_blocks<float>(Var<float>, Var<float>);
template Var<double> rotation_blocks<double>(Var<double>, Var<double>);
template Var<float> block_diagonal<float>(Var<float>, Index);
template Var<double> block_diagonal<double>(Var<double>, Index);
template Matrix<float> block_diagonal_matrix<float>(const Matrix<float>&, Index);
template Matrix<double> block_diagonal_matrix<double>(const Matrix<double>&, Index);

}  // namespace koop::koopman
