#pragma once
// Products with a block-diagonal A in the compact 2 x k form of block_diagonal.hpp, in double, for the block
// Riccati node (internal). For the 2 x 2 block at columns i, i+1 the compact form holds, column by column,
// a00 = A(i, i), a10 = A(i+1, i), a01 = A(i, i+1), a11 = A(i+1, i+1); a 1 x 1 block at i holds A(i, i) in row 0.
// Every function but mirror_lower (in place) writes an output that must not alias its inputs; the A products cost
// O(size of X), symmetric_times O(k^2 m). The hand-vectorised loops use the target's vector width (core/simd.hpp).

#include <algorithm>

#include "core/simd.hpp"
#include "koopman/small_kernels.hpp"
#include "tape/tape.hpp"

namespace koop::koopman::blocks {

using Map = MatMap<double>;
using CMap = ConstMatMap<double>;
/// Any column-major double matrix or map, without a copy.
using In = const Eigen::Ref<const Matrix<double>>&;
/// Any writable column-major double matrix or map (at any address), without a copy.
using Out = Eigen::Ref<Matrix<double>>;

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

/// Y = X A (transposed false) or X A^T (true), X any number of rows and k columns, plus, when b is given,
/// b coef (b rows x m with columns ldb apart, coef m x k): column operations on raw columns (the rows are often few,
/// m, where Eigen's per-column expressions cost more than the arithmetic).
inline void right_mul_any(const BlockMatrix& a, bool transposed, In x, Map y, const double* b = nullptr,
                          Index ldb = 0, const double* coef = nullptr, Index m = 0) {
  const Index rows = x.rows(), ldx = x.outerStride(), ldy = y.outerStride();
  const double* xd = x.data();
  double* yd = y.data();
  auto add_b = [&](Index col, double* __restrict yc) {
    for (Index j = 0; j < m; ++j) {
      const double cj = coef[col * m + j];
      const double* __restrict bj = b + j * ldb;
      for (Index r = 0; r < rows; ++r) yc[r] += bj[r] * cj;
    }
  };
  for (Index i = 0; i < 2 * a.pairs; i += 2) {
    const double a00 = a.at(0, i), a10 = a.at(1, i), a01 = a.at(0, i + 1), a11 = a.at(1, i + 1);
    const double c00 = a00, c10 = transposed ? a01 : a10, c01 = transposed ? a10 : a01, c11 = a11;
    const double *x0 = xd + i * ldx, *x1 = x0 + ldx;
    double *y0 = yd + i * ldy, *y1 = y0 + ldy;
    for (Index r = 0; r < rows; ++r) {
      const double u = x0[r], w = x1[r];
      y0[r] = c00 * u + c10 * w;
      y1[r] = c01 * u + c11 * w;
    }
    if (b) {
      add_b(i, y0);
      add_b(i + 1, y1);
    }
  }
  for (Index i = 2 * a.pairs; i < a.k; ++i) {
    const double c = a.at(0, i);
    const double* xi = xd + i * ldx;
    double* yi = yd + i * ldy;
    for (Index r = 0; r < rows; ++r) yi[r] = c * xi[r];
    if (b) add_b(i, yi);
  }
}

/// Y = X A (X any number of rows, k columns): column operations.
inline void right_mul(const BlockMatrix& a, In x, Map y) { right_mul_any(a, false, x, y); }

/// Y = X A^T: column operations.
inline void right_mul_t(const BlockMatrix& a, In x, Map y) { right_mul_any(a, true, x, y); }


/// Y = X B for a symmetric k x k X and a k x m B (Y k x m, not aliasing either). Up to 128 rows: four columns of
/// Y at a time, their sums kept in registers over one pass through X (no dot products to reduce, no stores until a
/// row chunk is done). Longer columns would be read a few lines at a time that way, so there Y(r, :) = X(:, r)^T B
/// (X's symmetry), one streamed column of X per row of Y.
inline void symmetric_times(In x, In b, Out y) {
  const Index ldx = x.outerStride(), ldb = b.outerStride(), ldy = y.outerStride();
  if (x.rows() > 128) {
    for (Index r = 0; r < x.rows(); ++r)
      for (Index j = 0; j < b.cols(); ++j) y(r, j) = x.col(r).dot(b.col(j));
    return;
  }
  for (Index j0 = 0; j0 < b.cols(); j0 += 4)
    small::product_columns(x.data(), ldx, x.rows(), x.cols(), b.data() + j0 * ldb, ldb,
                           std::min<Index>(4, b.cols() - j0), y.data() + j0 * ldy, ldy);
}

/// Per-row coefficients of a row operation y = A x or y = A^T x: y[r] = alpha[r] x[r] + beta[r] x[r ^ 1] inside the
/// 2 x 2 blocks (r < 2 pairs, r ^ 1 its partner row), y[r] = alpha[r] x[r] on the 1 x 1 blocks.
struct RowForm {
  double* alpha;  ///< k entries
  double* beta;   ///< k entries (0 on 1 x 1 blocks)
  Index k, pairs;
  /// The rows r0.. (r0 even) as a row form of their own.
  RowForm from_row(Index r0) const { return {alpha + r0, beta + r0, k - r0, std::max<Index>(0, pairs - r0 / 2)}; }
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

namespace detail {
/// apply_rows with M of g's columns fixed at compile time (M < 0: no add and no g; M = kAnyM: m at run time).
constexpr int kAnyM = 64;
template <int M>
void apply_rows_impl(const RowForm& f, const double* __restrict x, double* __restrict y,
                     const double* __restrict add, const double* __restrict g, Index g_stride,
                     const double* __restrict coef, Index m) {
  const double* __restrict al = f.alpha;
  const double* __restrict be = f.beta;
  const Index p2 = 2 * f.pairs, k = f.k;
  constexpr int fixed = M == kAnyM ? 0 : M;
  [[maybe_unused]] double c[fixed > 0 ? fixed : 1] = {};
  for (int j = 0; j < fixed; ++j) c[j] = coef[j];
  Index i = 0;
#if KOOP_HAVE_VECTOR_TYPES
  using V = simd::Vec<double>;
  constexpr Index L = simd::kLanes<double>;
  for (; i + L <= p2; i += L) {
    const V xv = simd::load(x + i);
    V out = simd::load(al + i) * xv + simd::load(be + i) * simd::swap_pairs(xv);
    if constexpr (M >= 0) {
      V rest = simd::load(add + i);  // add - sum_j coef[j] g(:, j), a chain of its own
      const Index mm = M == kAnyM ? m : M;
      for (Index j = 0; j < mm; ++j) rest -= (M == kAnyM ? coef[j] : c[j]) * simd::load(g + j * g_stride + i);
      out += rest;
    }
    simd::store(y + i, out);
  }
#endif
  const Index vectorised = i;
  for (; i < p2; i += 2) {
    const double x0 = x[i], x1 = x[i + 1];
    y[i] = al[i] * x0 + be[i] * x1;
    y[i + 1] = al[i + 1] * x1 + be[i + 1] * x0;
  }
  for (Index r = p2; r < k; ++r) y[r] = al[r] * x[r];
  if constexpr (M >= 0) {
    for (Index r = vectorised; r < k; ++r) {
      double rest = add[r];
      for (Index j = 0; j < m; ++j) rest -= coef[j] * g[j * g_stride + r];
      y[r] += rest;
    }
  }
}
}  // namespace detail

/// y = (A or A^T) x + add - sum_j coef[j] g(:, j) for one vector of k entries, with g k x m (columns g_stride
/// apart); add and g may be null (then m is 0). y must not alias x. A vector of rows at a time where they are all in
/// 2 x 2 blocks: y = alpha x + beta (x with each row pair swapped).
inline void apply_rows(const RowForm& f, const double* __restrict x, double* __restrict y,
                       const double* __restrict add = nullptr, const double* __restrict g = nullptr,
                       Index g_stride = 0, const double* __restrict coef = nullptr, Index m = 0) {
  if (!add) return detail::apply_rows_impl<-1>(f, x, y, add, g, g_stride, coef, 0);
  switch (m) {
    case 0: return detail::apply_rows_impl<0>(f, x, y, add, g, g_stride, coef, m);
    case 1: return detail::apply_rows_impl<1>(f, x, y, add, g, g_stride, coef, m);
    case 2: return detail::apply_rows_impl<2>(f, x, y, add, g, g_stride, coef, m);
    case 3: return detail::apply_rows_impl<3>(f, x, y, add, g, g_stride, coef, m);
    case 4: return detail::apply_rows_impl<4>(f, x, y, add, g, g_stride, coef, m);
    default: return detail::apply_rows_impl<detail::kAnyM>(f, x, y, add, g, g_stride, coef, m);
  }
}

namespace detail {
template <int M>
void block_column_pair_impl(const RowForm& f, const double* __restrict s0, const double* __restrict s1,
                            const double* a, const double* __restrict add0, const double* __restrict add1,
                            const double* __restrict g, Index g_stride, const double* __restrict coef0,
                            const double* __restrict coef1, Index m, double* __restrict y0, double* __restrict y1) {
  const double* __restrict al = f.alpha;
  const double* __restrict be = f.beta;
  const double a00 = a[0], a10 = a[1], a01 = a[2], a11 = a[3];
  const Index p2 = 2 * f.pairs, k = f.k, mm = M == kAnyM ? m : M;
  // rest_w = add_w - sum_j coef_w[j] g(:, j), a chain of its own beside the row operation
  auto rest = [&](const double* add, const double* coef, Index r) {
    double v = add[r];
    for (Index j = 0; j < mm; ++j) v -= coef[j] * g[j * g_stride + r];
    return v;
  };
  Index i = 0;
#if KOOP_HAVE_VECTOR_TYPES
  using V = simd::Vec<double>;
  constexpr Index L = simd::kLanes<double>;
  for (; i + L <= p2; i += L) {
    const V u = simd::load(s0 + i), w = simd::load(s1 + i);
    const V x0 = a00 * u + a10 * w, x1 = a01 * u + a11 * w;  // the block column of S A, rows i..i+L
    const V alv = simd::load(al + i), bev = simd::load(be + i);
    V o0 = alv * x0 + bev * simd::swap_pairs(x0), o1 = alv * x1 + bev * simd::swap_pairs(x1);
    V r0 = simd::load(add0 + i), r1 = simd::load(add1 + i);
    for (Index j = 0; j < mm; ++j) {
      const V gj = simd::load(g + j * g_stride + i);
      r0 -= coef0[j] * gj;
      r1 -= coef1[j] * gj;
    }
    o0 += r0;
    o1 += r1;
    simd::store(y0 + i, o0);
    simd::store(y1 + i, o1);
  }
#endif
  for (; i < p2; i += 2) {
    const double u0 = s0[i], w0 = s1[i], u1 = s0[i + 1], w1 = s1[i + 1];
    const double x00 = a00 * u0 + a10 * w0, x01 = a00 * u1 + a10 * w1;  // (S A)(i.., c), rows i and i + 1
    const double x10 = a01 * u0 + a11 * w0, x11 = a01 * u1 + a11 * w1;  // (S A)(i.., c + 1)
    y0[i] = al[i] * x00 + be[i] * x01 + rest(add0, coef0, i);
    y0[i + 1] = al[i + 1] * x01 + be[i + 1] * x00 + rest(add0, coef0, i + 1);
    y1[i] = al[i] * x10 + be[i] * x11 + rest(add1, coef1, i);
    y1[i + 1] = al[i + 1] * x11 + be[i + 1] * x10 + rest(add1, coef1, i + 1);
  }
  for (Index r = p2; r < k; ++r) {
    y0[r] = al[r] * (a00 * s0[r] + a10 * s1[r]) + rest(add0, coef0, r);
    y1[r] = al[r] * (a01 * s0[r] + a11 * s1[r]) + rest(add1, coef1, r);
  }
}
}  // namespace detail

/// The two columns c, c + 1 of Y = A^T (S A) + add - G coef for A's 2 x 2 block at c, over the rows of the row
/// form f of A^T (from_row of some even row; the pointers start at that row): s0, s1 columns c, c + 1 of S, a the
/// block's compact coefficients (a00, a10, a01, a11), add0, add1 and y0, y1 columns c, c + 1 of add and Y, G k x m
/// (columns g_stride apart), coef0 and coef1 the m coefficients of each column. The block column of S A is formed
/// a vector of rows at a time and used at once: one pass, nothing stored but Y.
inline void block_column_pair(const RowForm& f, const double* __restrict s0, const double* __restrict s1,
                              const double* a, const double* __restrict add0, const double* __restrict add1,
                              const double* __restrict g, Index g_stride, const double* __restrict coef0,
                              const double* __restrict coef1, Index m, double* __restrict y0,
                              double* __restrict y1) {
  switch (m) {
#define KOOP_PAIR_CASE(M) \
  case M: return detail::block_column_pair_impl<M>(f, s0, s1, a, add0, add1, g, g_stride, coef0, coef1, m, y0, y1);
    KOOP_PAIR_CASE(0)
    KOOP_PAIR_CASE(1)
    KOOP_PAIR_CASE(2)
    KOOP_PAIR_CASE(3)
    KOOP_PAIR_CASE(4)
#undef KOOP_PAIR_CASE
    default:
      return detail::block_column_pair_impl<detail::kAnyM>(f, s0, s1, a, add0, add1, g, g_stride, coef0, coef1, m,
                                                           y0, y1);
  }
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

namespace detail {
/// mirror_lower with M columns of b (0 to 4) fixed at compile time, so that y's sums stay in registers.
template <int M>
void mirror_lower_times(Map a, const double* b, Index ldb, double* y, Index ldy) {
  using P = Eigen::internal::packet_traits<double>::type;
  using Eigen::internal::padd;
  using Eigen::internal::ploadu;
  using Eigen::internal::pmadd;
  using Eigen::internal::pset1;
  using Eigen::internal::pstoreu;
  constexpr Index n = Eigen::internal::unpacket_traits<P>::size;
  using Tile = Eigen::internal::PacketBlock<P, n>;
  const Index k = a.rows(), kn = k / n * n, ld = a.outerStride();
  double* d = a.data();
  for (Index j = 0; j < M; ++j) std::fill(y + j * ldy, y + j * ldy + k, 0.0);
  // acc[0] + acc[1] += sum_c tile[c] b(col0 + c, j), as two chains so that the multiply-adds overlap
  auto add_tile = [&](const Tile& tile, Index col0, Index j, P* acc) {
    for (Index c = 0; c < n; ++c) acc[c % 2] = pmadd(tile.packet[c], pset1<P>(b[j * ldb + col0 + c]), acc[c % 2]);
  };
  for (Index jb = 0; jb < kn; jb += n) {
    for (Index c = 1; c < n; ++c)  // the diagonal tile
      for (Index r = 0; r < c; ++r) d[(jb + c) * ld + jb + r] = d[(jb + r) * ld + jb + c];
    P up[M > 0 ? M : 1][2];  // y(jb.., j), kept in registers over the tiles below the diagonal
    if constexpr (M > 0) {
      Tile diag;
      for (Index c = 0; c < n; ++c) diag.packet[c] = ploadu<P>(d + (jb + c) * ld + jb);
      for (Index j = 0; j < M; ++j) {
        up[j][0] = ploadu<P>(y + j * ldy + jb);
        up[j][1] = pset1<P>(0.0);
        add_tile(diag, jb, j, up[j]);
      }
    }
    for (Index ib = jb + n; ib < kn; ib += n) {
      Tile tile;  // a(ib.., jb..), column by column
      for (Index c = 0; c < n; ++c) tile.packet[c] = ploadu<P>(d + (jb + c) * ld + ib);
      for (Index j = 0; j < M; ++j) {
        P low[2] = {ploadu<P>(y + j * ldy + ib), pset1<P>(0.0)};
        add_tile(tile, jb, j, low);
        pstoreu(y + j * ldy + ib, padd(low[0], low[1]));
      }
      Eigen::internal::ptranspose(tile);  // now a(jb.., ib..), column by column
      for (Index c = 0; c < n; ++c) pstoreu(d + (ib + c) * ld + jb, tile.packet[c]);
      for (Index j = 0; j < M; ++j) add_tile(tile, ib, j, up[j]);
    }
    for (Index j = 0; j < M; ++j) pstoreu(y + j * ldy + jb, padd(up[j][0], up[j][1]));
  }
  for (Index j = 0; j < k; ++j)  // the last k - kn rows
    for (Index i = std::max(kn, j + 1); i < k; ++i) d[i * ld + j] = d[j * ld + i];
  if (kn < k)
    for (Index j = 0; j < M; ++j)  // what the tiles left out: rows kn.. in full, and columns kn.. of the rows above
      for (Index r = 0; r < k; ++r) {
        double sum = 0;
        for (Index c = r < kn ? kn : 0; c < k; ++c) sum += d[c * ld + r] * b[j * ldb + c];
        y[j * ldy + r] += sum;
      }
}
}  // namespace detail

/// a := its lower triangle mirrored onto the upper, in place (square, contiguous columns), in tiles of one SIMD
/// packet square transposed in registers; a is then exactly symmetric. With b (k x m) also y = a b (the mirrored
/// a; k x m, not aliasing a or b; both with contiguous columns), up to 4 columns of b from the same tiles while they
/// are in registers (symmetric_times does the rest): no second pass over a.
inline void mirror_lower(Map a, const double* b = nullptr, Index m = 0, double* y = nullptr) {
  const Index ld = a.rows(), fused = b ? std::min<Index>(m, 4) : 0;
  switch (fused) {
    case 0: detail::mirror_lower_times<0>(a, b, ld, y, ld); break;
    case 1: detail::mirror_lower_times<1>(a, b, ld, y, ld); break;
    case 2: detail::mirror_lower_times<2>(a, b, ld, y, ld); break;
    case 3: detail::mirror_lower_times<3>(a, b, ld, y, ld); break;
    default: detail::mirror_lower_times<4>(a, b, ld, y, ld); break;
  }
  if (b && m > fused)
    symmetric_times(ConstMatMap<double>(a.data(), ld, ld), small::UCMap(b + fused * ld, ld, m - fused),
                    small::UMap(y + fused * ld, ld, m - fused));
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
/// per pattern entry, into the compact 2 x k adjoint g. A 2 x 2 block's four dot products share one pass over its
/// two columns of X and of Y for 16 to 128 rows; fewer rows (as for m x k inputs with small m), or columns long
/// enough that four streams at once cost more than they save, take the plain dot products.
inline void pattern_dot(const BlockMatrix& a, In x, In y, double scale, Map g) {
  [[maybe_unused]] const Index rows = x.rows();
  Index c = 0;
#if KOOP_HAVE_VECTOR_TYPES
  if (rows >= 16 && rows <= 128) {
    using V = simd::Vec<double>;
    constexpr Index L = simd::kLanes<double>;
    const Index ldx = x.outerStride(), ldy = y.outerStride(), rv = rows / L * L;
    for (; c < 2 * a.pairs; c += 2) {
      const double *x0 = x.data() + c * ldx, *x1 = x0 + ldx, *y0 = y.data() + c * ldy, *y1 = y0 + ldy;
      V d00 = {}, d10 = {}, d01 = {}, d11 = {};  // d_ij = x_i . y_j
      for (Index r = 0; r < rv; r += L) {
        const V u0 = simd::load(x0 + r), u1 = simd::load(x1 + r), w0 = simd::load(y0 + r), w1 = simd::load(y1 + r);
        d00 += u0 * w0;
        d10 += u1 * w0;
        d01 += u0 * w1;
        d11 += u1 * w1;
      }
      double s00 = simd::sum<double>(d00), s10 = simd::sum<double>(d10), s01 = simd::sum<double>(d01),
             s11 = simd::sum<double>(d11);
      for (Index r = rv; r < rows; ++r) {
        s00 += x0[r] * y0[r];
        s10 += x1[r] * y0[r];
        s01 += x0[r] * y1[r];
        s11 += x1[r] * y1[r];
      }
      g(0, c) += scale * s00;
      g(1, c) += scale * s10;
      g(0, c + 1) += scale * s01;
      g(1, c + 1) += scale * s11;
    }
  }
#endif
  for (; c < a.k; ++c) {
    const Index base = c < 2 * a.pairs ? c - c % 2 : c;
    g(0, c) += scale * x.col(base).dot(y.col(c));
    if (c < 2 * a.pairs) g(1, c) += scale * x.col(base + 1).dot(y.col(c));
  }
}

}  // namespace koop::koopman::blocks
