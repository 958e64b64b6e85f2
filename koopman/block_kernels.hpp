#pragma once
// Products with a block-diagonal A in the compact 2 x k form of block_diagonal.hpp, in double, for the block
// Riccati node (internal). For the 2 x 2 block at columns i, i+1 the compact form holds, column by column,
// a00 = A(i, i), a10 = A(i+1, i), a01 = A(i, i+1), a11 = A(i+1, i+1); a 1 x 1 block at i holds A(i, i) in row 0.
// Every function but the mirrors (in place) writes an output that must not alias its inputs; the A products cost
// O(size of X), symmetric_times and lower_symmetric_times O(k^2 m). The hand-vectorised loops use the target's
// vector width (core/simd.hpp).

#include <algorithm>

#include "koop/core/simd.hpp"
#include "koop/koopman/small_kernels.hpp"
#include "koop/tape/tape.hpp"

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
/// lower_update with M of g's columns fixed at compile time (kAnyM: m at run time) and add given or not.
template <int M, bool Add>
void lower_update_impl(const BlockMatrix& a, const RowForm& at, const double* __restrict s,
                       const double* __restrict add, const double* __restrict diag, const double* __restrict g,
                       const double* __restrict coef, Index m, double* __restrict y) {
  const double* __restrict al = at.alpha;
  const double* __restrict be = at.beta;
  const Index k = a.k, p2 = 2 * a.pairs, mm = M == kAnyM ? m : M;
  // add(r, col) - sum_j coef(j, col) g(r, j), for the rows the vector loop leaves
  auto rest = [&](Index col, Index r) {
    double v = Add ? add[col * k + r] : 0.0;
    for (Index j = 0; j < mm; ++j) v -= coef[col * m + j] * g[j * k + r];
    return v;
  };
#if KOOP_HAVE_VECTOR_TYPES
  using V = simd::Vec<double>;
  constexpr Index L = simd::kLanes<double>;
  // Rows i..i+L of columns c, c + 1 of the result for a 2 x 2 block: the block column of S A from S's columns,
  // then A^T's row operation (coefficients alv, bev), add, and minus G coef (gj(j): G's rows i.. of column j).
  auto pair_rows = [&](Index c, Index i, const V& alv, const V& bev, auto&& gj) {
    const V u = simd::load(s + c * k + i), w = simd::load(s + (c + 1) * k + i);
    const V x0 = a.at(0, c) * u + a.at(1, c) * w, x1 = a.at(0, c + 1) * u + a.at(1, c + 1) * w;
    V o0 = alv * x0, o1 = alv * x1;
    if constexpr (Add) {
      o0 += simd::load(add + c * k + i);
      o1 += simd::load(add + (c + 1) * k + i);
    }
    o0 += bev * simd::swap_pairs(x0);
    o1 += bev * simd::swap_pairs(x1);
    for (Index j = 0; j < mm; ++j) {
      const V gv = gj(j);
      o0 -= coef[c * m + j] * gv;
      o1 -= coef[(c + 1) * m + j] * gv;
    }
    simd::store(y + c * k + i, o0);
    simd::store(y + (c + 1) * k + i, o1);
  };
  if constexpr (M != kAnyM && 8 % L == 0) {
    if (p2 == k && k % 8 == 0 && k <= 64) {
      // Every block 2 x 2 and whole row chunks: the chunks outermost, so that A^T's row coefficients and G's rows
      // are loaded once per chunk and the loop over the block columns that reach the chunk (those before its end)
      // runs long; column-outer, its trip count changed with every column pair (k 64: 1.13x the step). The same
      // operations per entry. Each chunk reads across the columns of S before its end, which pays while S stays
      // in L1 (32 KB at k 64); at k 128 it was 1.6x slower than column by column.
      for (Index i = 0; i < k; i += L) {
        const Index end = i / 8 * 8 + 8;  // the block columns c < end have rows in this chunk
        const V alv = simd::load(al + i), bev = simd::load(be + i);
        V gv[M > 0 ? M : 1];
        for (Index j = 0; j < M; ++j) gv[j] = simd::load(g + j * k + i);
        for (Index c = 0; c < end; c += 2) pair_rows(c, i, alv, bev, [&](Index j) { return gv[j]; });
      }
      if (diag)
        for (Index c = 0; c < k; ++c) y[c * k + c] += diag[c];
      return;
    }
  }
#endif
  for (Index c = 0; c < k;) {
    const Index r0 = c / 8 * 8;  // the row chunk that holds the diagonal; rows above it are the mirror's
    const double* __restrict s0 = s + c * k;
    double* __restrict y0 = y + c * k;
    if (c >= p2) {  // a 1 x 1 block: (S A)(:, c) = a00 S(:, c), then the row operation of A^T
      const double a00 = a.at(0, c);
      for (Index r = r0; r < k; ++r) {
        const double partner = r < p2 ? be[r] * s0[r ^ 1] : 0.0;
        y0[r] = a00 * (al[r] * s0[r] + partner) + rest(c, r);
      }
      if (diag) y0[c] += diag[c];
      c += 1;
      continue;
    }
    const double* __restrict s1 = s0 + k;
    double* __restrict y1 = y0 + k;
    const double a00 = a.at(0, c), a10 = a.at(1, c), a01 = a.at(0, c + 1), a11 = a.at(1, c + 1);
    Index i = r0;
#if KOOP_HAVE_VECTOR_TYPES
    for (; i + L <= p2; i += L)
      pair_rows(c, i, simd::load(al + i), simd::load(be + i), [&](Index j) { return simd::load(g + j * k + i); });
#endif
    for (; i < p2; i += 2) {
      const double u0 = s0[i], w0 = s1[i], u1 = s0[i + 1], w1 = s1[i + 1];
      const double x00 = a00 * u0 + a10 * w0, x01 = a00 * u1 + a10 * w1;  // (S A)(i.., c), rows i and i + 1
      const double x10 = a01 * u0 + a11 * w0, x11 = a01 * u1 + a11 * w1;  // (S A)(i.., c + 1)
      y0[i] = al[i] * x00 + be[i] * x01 + rest(c, i);
      y0[i + 1] = al[i + 1] * x01 + be[i + 1] * x00 + rest(c, i + 1);
      y1[i] = al[i] * x10 + be[i] * x11 + rest(c + 1, i);
      y1[i + 1] = al[i + 1] * x11 + be[i + 1] * x10 + rest(c + 1, i + 1);
    }
    for (Index r = p2; r < k; ++r) {
      y0[r] = al[r] * (a00 * s0[r] + a10 * s1[r]) + rest(c, r);
      y1[r] = al[r] * (a01 * s0[r] + a11 * s1[r]) + rest(c + 1, r);
    }
    if (diag) {
      y0[c] += diag[c];
      y1[c + 1] += diag[c + 1];
    }
    c += 2;
  }
}

template <bool Add>
void lower_update_any_m(const BlockMatrix& a, const RowForm& at, const double* s, const double* add,
                        const double* diag, const double* g, const double* coef, Index m, double* y) {
  switch (m) {
    case 0: return lower_update_impl<0, Add>(a, at, s, add, diag, g, coef, m, y);
    case 1: return lower_update_impl<1, Add>(a, at, s, add, diag, g, coef, m, y);
    case 2: return lower_update_impl<2, Add>(a, at, s, add, diag, g, coef, m, y);
    case 3: return lower_update_impl<3, Add>(a, at, s, add, diag, g, coef, m, y);
    case 4: return lower_update_impl<4, Add>(a, at, s, add, diag, g, coef, m, y);
    default: return lower_update_impl<kAnyM, Add>(a, at, s, add, diag, g, coef, m, y);
  }
}
}  // namespace detail

/// The lower triangle of Y = A^T S A + add - G coef (with every row of the 8-row chunk that holds the diagonal, so
/// that mirror_diagonal_chunks can make them symmetric), for A block-diagonal with row form `at` of A^T, S k x k
/// (column c of S A is formed from columns c, c + 1 of S a vector of rows at a time and used at once; S's upper
/// triangle is read only inside the diagonal chunks), add k x k or null (zero), diag k entries added to Y's diagonal
/// or null, G k x m, coef m x k (column c at coef + c m), Y k x k; all with contiguous columns. One call per step.
inline void lower_update(const BlockMatrix& a, const RowForm& at, const double* s, const double* add,
                         const double* diag, const double* g, const double* coef, Index m, double* y) {
  if (add) return detail::lower_update_any_m<true>(a, at, s, add, diag, g, coef, m, y);
  return detail::lower_update_any_m<false>(a, at, s, add, diag, g, coef, m, y);
}

// Eigen's packet types carry vector attributes that GCC drops (harmlessly) when they name a template argument.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wignored-attributes"
#endif

namespace detail {
using Eigen::internal::padd;
using Eigen::internal::ploadu;
using Eigen::internal::pmadd;
using Eigen::internal::pset1;
using Eigen::internal::pstoreu;
/// The target's packet of doubles, how many it holds, and a square tile of them (a column per packet).
using Packet = Eigen::internal::packet_traits<double>::type;
inline constexpr Index kPacket = Eigen::internal::unpacket_traits<Packet>::size;
using PacketTile = Eigen::internal::PacketBlock<Packet, kPacket>;

/// acc[0] + acc[1] += sum_c tile[c] b[c] (b: kPacket doubles), as two chains so that the multiply-adds overlap.
inline void add_tile_times(const PacketTile& tile, const double* b, Packet* acc) {
  for (Index c = 0; c < kPacket; ++c) acc[c % 2] = pmadd(tile.packet[c], pset1<Packet>(b[c]), acc[c % 2]);
}
}  // namespace detail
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
  using P = Packet;
  using Tile = PacketTile;
  constexpr Index n = kPacket;
  const Index k = a.rows(), kn = k / n * n, ld = a.outerStride();
  double* d = a.data();
  for (Index j = 0; j < M; ++j) std::fill(y + j * ldy, y + j * ldy + k, 0.0);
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
        add_tile_times(diag, b + j * ldb + jb, up[j]);
      }
    }
    for (Index ib = jb + n; ib < kn; ib += n) {
      Tile tile;  // a(ib.., jb..), column by column
      for (Index c = 0; c < n; ++c) tile.packet[c] = ploadu<P>(d + (jb + c) * ld + ib);
      for (Index j = 0; j < M; ++j) {
        P low[2] = {ploadu<P>(y + j * ldy + ib), pset1<P>(0.0)};
        add_tile_times(tile, b + j * ldb + jb, low);
        pstoreu(y + j * ldy + ib, padd(low[0], low[1]));
      }
      Eigen::internal::ptranspose(tile);  // now a(jb.., ib..), column by column
      for (Index c = 0; c < n; ++c) pstoreu(d + (ib + c) * ld + jb, tile.packet[c]);
      for (Index j = 0; j < M; ++j) add_tile_times(tile, b + j * ldb + ib, up[j]);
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

/// Mirrors the lower triangle of each 8 x 8 diagonal chunk of a (square, contiguous columns) onto its upper: the
/// part of the upper triangle that lower_update reads of S. Where a packet holds 8 doubles, a whole chunk is one
/// tile transposed in registers, each column's upper lanes blended in from the transpose.
inline void mirror_diagonal_chunks(Map a) {
  using detail::kPacket;
  const Index k = a.rows();
  double* d = a.data();
  Index c0 = 0;
  if constexpr (kPacket == 8) {
    for (; c0 + 8 <= k; c0 += 8) {
      detail::PacketTile columns, rows;
      for (Index c = 0; c < kPacket; ++c)
        columns.packet[c] = rows.packet[c] = detail::ploadu<detail::Packet>(d + (c0 + c) * k + c0);
      Eigen::internal::ptranspose(rows);
      for (Index c = 1; c < kPacket; ++c) {
        Eigen::internal::Selector<kPacket> above;  // the rows above the diagonal
        for (Index r = 0; r < kPacket; ++r) above.select[r] = r < c;
        detail::pstoreu(d + (c0 + c) * k + c0, Eigen::internal::pblend(above, rows.packet[c], columns.packet[c]));
      }
    }
  }
  for (; c0 < k; c0 += 8)
    for (Index c = c0 + 1; c < std::min(c0 + 8, k); ++c)
      for (Index r = c0; r < c; ++r) d[c * k + r] = d[r * k + c];
}

namespace detail {
/// lower_symmetric_times for M (1 or 2) columns of b.
template <int M>
void lower_symmetric_columns(const double* a, Index k, const double* b, double* y) {
  using P = Packet;
  using Tile = PacketTile;
  constexpr Index n = kPacket;
  const Index kn = k / n * n;
  for (Index j = 0; j < M; ++j) std::fill(y + j * k, y + (j + 1) * k, 0.0);
  for (Index jb = 0; jb < kn; jb += n) {
    Tile tile;  // the diagonal tile (inside a mirrored chunk), then each tile below it, column by column
    for (Index c = 0; c < n; ++c) tile.packet[c] = ploadu<P>(a + (jb + c) * k + jb);
    for (Index j = 0; j < M; ++j) {  // y(jb.., j) += the diagonal tile's share
      P up[2] = {ploadu<P>(y + j * k + jb), pset1<P>(0.0)};
      add_tile_times(tile, b + j * k + jb, up);
      pstoreu(y + j * k + jb, padd(up[0], up[1]));
    }
    // Lane l of above[j].packet[c]: the sum over the tiles below of a(ib + l, jb + c) b(ib + l, j). Nothing else
    // stays in registers over the loop, so that the tile, these and a few temporaries fit without spills.
    Tile above[M];
    for (Index j = 0; j < M; ++j)
      for (Index c = 0; c < n; ++c) above[j].packet[c] = pset1<P>(0.0);
    for (Index ib = jb + n; ib < kn; ib += n) {
      for (Index c = 0; c < n; ++c) tile.packet[c] = ploadu<P>(a + (jb + c) * k + ib);
      for (Index j = 0; j < M; ++j) {
        P low = ploadu<P>(y + j * k + ib);  // y(ib.., j) += a(ib.., jb..) b(jb.., j)
        for (Index c = 0; c < n; ++c) low = pmadd(tile.packet[c], pset1<P>(b[j * k + jb + c]), low);
        pstoreu(y + j * k + ib, low);
        const P bj = ploadu<P>(b + j * k + ib);  // and y(jb.., j) += a(ib.., jb..)^T b(ib.., j), lane by lane
        for (Index c = 0; c < n; ++c) above[j].packet[c] = pmadd(tile.packet[c], bj, above[j].packet[c]);
      }
    }
    for (Index j = 0; j < M; ++j) {  // lane c of the sum of the transposed partial sums: y(jb + c, j)'s share
      Eigen::internal::ptranspose(above[j]);
      P total = ploadu<P>(y + j * k + jb);
      for (Index c = 0; c < n; ++c) total = padd(total, above[j].packet[c]);
      pstoreu(y + j * k + jb, total);
    }
  }
  // Rows kn.. (fewer than n): left of kn from the lower triangle, in the corner (inside a mirrored chunk) in full.
  for (Index r = kn; r < k; ++r)
    for (Index j = 0; j < M; ++j) {
      const double* bj = b + j * k;
      double* yj = y + j * k;
      double sum = 0;
      for (Index c = 0; c < kn; ++c) {
        sum += a[c * k + r] * bj[c];
        yj[c] += a[c * k + r] * bj[r];
      }
      for (Index c = kn; c < k; ++c) sum += a[c * k + r] * bj[c];
      yj[r] += sum;
    }
}
}  // namespace detail

/// Y = S B for a symmetric k x k S known by its lower triangle and its mirrored 8 x 8 diagonal chunks (nothing else
/// above the diagonal is read), B k x m, Y k x m (all with contiguous columns; Y aliases neither): each tile below
/// the diagonal is read once for both of its products, without a transpose.
inline void lower_symmetric_times(const double* s, Index k, const double* b, Index m, double* y) {
  Index j = 0;
  for (; j + 2 <= m; j += 2) detail::lower_symmetric_columns<2>(s, k, b + j * k, y + j * k);
  if (j < m) detail::lower_symmetric_columns<1>(s, k, b + j * k, y + j * k);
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
