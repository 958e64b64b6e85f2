#pragma once
// Products with a block-diagonal A in the compact 2 x k form of block_diagonal.hpp, in double, for the block
// Riccati node (internal). For the 2 x 2 block at columns i, i+1 the compact form holds, column by column,
// a00 = A(i, i), a10 = A(i+1, i), a01 = A(i, i+1), a11 = A(i+1, i+1); a 1 x 1 block at i holds A(i, i) in row 0.
// Every function writes its output (which must not alias its input) and costs O(size of X).

#include <algorithm>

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
  /// The block starting at column `col` (2 x 2 if col < 2 pairs, else 1 x 1) as a block matrix of its own.
  BlockMatrix block_at(Index col) const {
    return col < 2 * pairs ? BlockMatrix{c + 2 * col, 2, 1} : BlockMatrix{c + 2 * col, 1, 0};
  }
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

/// Per-row coefficients of a row operation y = A x or y = A^T x: y[r] = alpha[r] x[r] + beta[r] x[r ^ 1] inside the
/// 2 x 2 blocks (r < 2 pairs, r ^ 1 its partner row), y[r] = alpha[r] x[r] on the 1 x 1 blocks.
struct RowForm {
  double* alpha;  ///< k entries
  double* beta;   ///< k entries (0 on 1 x 1 blocks)
  Index k, pairs;
};

/// Fills f with the coefficients of A (transposed false) or A^T (true).
inline void fill_row_form(const BlockMatrix& a, bool transposed, RowForm f) {
  for (Index i = 0; i < 2 * a.pairs; i += 2) {
    const double a00 = a.at(0, i), a10 = a.at(1, i), a01 = a.at(0, i + 1), a11 = a.at(1, i + 1);
    f.alpha[i] = a00;
    f.alpha[i + 1] = a11;
    f.beta[i] = transposed ? a10 : a01;
    f.beta[i + 1] = transposed ? a01 : a10;
  }
  for (Index i = 2 * a.pairs; i < a.k; ++i) {
    f.alpha[i] = a.at(0, i);
    f.beta[i] = 0;
  }
}

/// y = (A or A^T) x for one vector of k entries (y must not alias x).
inline void apply_rows(const RowForm& f, const double* __restrict x, double* __restrict y) {
  const double* __restrict al = f.alpha;
  const double* __restrict be = f.beta;
  const Index p2 = 2 * f.pairs;
  for (Index i = 0; i < p2; i += 2) {
    const double x0 = x[i], x1 = x[i + 1];
    y[i] = al[i] * x0 + be[i] * x1;
    y[i + 1] = al[i + 1] * x1 + be[i + 1] * x0;
  }
  for (Index r = p2; r < f.k; ++r) y[r] = al[r] * x[r];
}

// Eigen's packet types carry vector attributes that GCC drops (harmlessly) when they name a template argument.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wignored-attributes"
#endif
/// out = (in + in^T) / 2 for a square matrix (out must not alias in; both with contiguous columns), in tiles of one
/// SIMD packet square transposed in registers; out is exactly symmetric.
inline void symmetrize(In in, Map out) {
  using P = Eigen::internal::packet_traits<double>::type;
  constexpr Index n = Eigen::internal::unpacket_traits<P>::size;
  const Index k = in.rows(), kn = k / n * n, ld_in = in.outerStride(), ld_out = out.outerStride();
  const double* a = in.data();
  double* o = out.data();
  const P half = Eigen::internal::pset1<P>(0.5);
  for (Index jb = 0; jb < kn; jb += n)
    for (Index ib = jb; ib < kn; ib += n) {
      Eigen::internal::PacketBlock<P, n> lower, upper;  // in(ib.., jb..) and in(jb.., ib..), column by column
      for (Index c = 0; c < n; ++c) {
        lower.packet[c] = Eigen::internal::ploadu<P>(a + (jb + c) * ld_in + ib);
        upper.packet[c] = Eigen::internal::ploadu<P>(a + (ib + c) * ld_in + jb);
      }
      Eigen::internal::ptranspose(upper);
      for (Index c = 0; c < n; ++c)
        lower.packet[c] = Eigen::internal::pmul(half, Eigen::internal::padd(lower.packet[c], upper.packet[c]));
      for (Index c = 0; c < n; ++c) Eigen::internal::pstoreu(o + (jb + c) * ld_out + ib, lower.packet[c]);
      Eigen::internal::ptranspose(lower);
      for (Index c = 0; c < n; ++c) Eigen::internal::pstoreu(o + (ib + c) * ld_out + jb, lower.packet[c]);
    }
  for (Index j = 0; j < k; ++j)  // the last k - kn rows and columns
    for (Index i = std::max(kn, j); i < k; ++i) {
      const double v = 0.5 * (in(i, j) + in(j, i));
      out(i, j) = v;
      out(j, i) = v;
    }
}
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif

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
