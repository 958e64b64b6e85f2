#pragma once
// Products with a block-diagonal A in the compact 2 x k form of block_diagonal.hpp, in double, for the block
// Riccati node (internal). For the 2 x 2 block at columns i, i+1 the compact form holds, column by column,
// a00 = A(i, i), a10 = A(i+1, i), a01 = A(i, i+1), a11 = A(i+1, i+1); a 1 x 1 block at i holds A(i, i) in row 0.
// Every function writes its output (which must not alias its input) and costs O(size of X).

#include "tape/tape.hpp"

namespace koop::koopman::blocks {

using Map = MatMap<double>;
using CMap = ConstMatMap<double>;
/// Any column-major double matrix or map, without a copy.
using In = const Eigen::Ref<const Matrix<double>>&;

/// A block-diagonal k x k matrix as its compact 2 x k form and its number of 2 x 2 blocks.
struct BlockMatrix {
  const double* c;  ///< 2 x k, column-major
  Index k, pairs;
  double at(Index row_in_block, Index col) const { return c[2 * col + row_in_block]; }
};

/// Y = X A (X any number of rows, k columns): column operations.
inline void right_mul(const BlockMatrix& a, In x, Map y) {
  for (Index i = 0; i < 2 * a.pairs; i += 2) {
    const double a00 = a.at(0, i), a10 = a.at(1, i), a01 = a.at(0, i + 1), a11 = a.at(1, i + 1);
    y.col(i) = a00 * x.col(i) + a10 * x.col(i + 1);
    y.col(i + 1) = a01 * x.col(i) + a11 * x.col(i + 1);
  }
  for (Index i = 2 * a.pairs; i < a.k; ++i) y.col(i) = a.at(0, i) * x.col(i);
}

/// Y = X A^T: column operations.
inline void right_mul_t(const BlockMatrix& a, In x, Map y) {
  for (Index i = 0; i < 2 * a.pairs; i += 2) {
    const double a00 = a.at(0, i), a10 = a.at(1, i), a01 = a.at(0, i + 1), a11 = a.at(1, i + 1);
    y.col(i) = a00 * x.col(i) + a01 * x.col(i + 1);
    y.col(i + 1) = a10 * x.col(i) + a11 * x.col(i + 1);
  }
  for (Index i = 2 * a.pairs; i < a.k; ++i) y.col(i) = a.at(0, i) * x.col(i);
}

/// Y = A X (Transposed false) or A^T X (true), X k rows: row operations, one column at a time.
template <bool Transposed>
inline void left_mul(const BlockMatrix& a, In x, Map y) {
  const Index k = a.k, p2 = 2 * a.pairs, stride_x = x.outerStride(), stride_y = y.outerStride();
  for (Index col = 0; col < x.cols(); ++col) {
    const double* xc = x.data() + col * stride_x;
    double* yc = y.data() + col * stride_y;
    for (Index i = 0; i < p2; i += 2) {
      const double* blk = a.c + 2 * i;  // a00 a10 a01 a11
      const double x0 = xc[i], x1 = xc[i + 1];
      if constexpr (Transposed) {
        yc[i] = blk[0] * x0 + blk[1] * x1;
        yc[i + 1] = blk[2] * x0 + blk[3] * x1;
      } else {
        yc[i] = blk[0] * x0 + blk[2] * x1;
        yc[i + 1] = blk[1] * x0 + blk[3] * x1;
      }
    }
    for (Index i = p2; i < k; ++i) yc[i] = a.c[2 * i] * xc[i];
  }
}

/// G(r, c) += scale * x(r) y(c) on A's pattern, into the compact 2 x k adjoint g (x, y k x 1).
inline void pattern_outer(const BlockMatrix& a, In x, In y, double scale, Map g) {
  for (Index c = 0; c < a.k; ++c) {
    const Index base = c < 2 * a.pairs ? c - c % 2 : c;
    g(0, c) += scale * x(base, 0) * y(c, 0);
    if (c < 2 * a.pairs) g(1, c) += scale * x(base + 1, 0) * y(c, 0);
  }
}

/// G(r, c) += scale * (X^T Y)(r, c) on A's pattern (X, Y with k columns and equal rows): one dot product of columns
/// per pattern entry, into the compact 2 x k adjoint g.
inline void pattern_dot(const BlockMatrix& a, In x, In y, double scale, Map g) {
  for (Index c = 0; c < a.k; ++c) {
    const Index base = c < 2 * a.pairs ? c - c % 2 : c;
    g(0, c) += scale * x.col(base).dot(y.col(c));
    if (c < 2 * a.pairs) g(1, c) += scale * x.col(base + 1).dot(y.col(c));
  }
}

}  // namespace koop::koopman::blocks
