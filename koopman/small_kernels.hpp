#pragma once
// Small dense kernels in double that both Riccati nodes use (internal): register-blocked products for the short
// columns of a latent (k up to ~128), tall transposes, the m x m solve on a transpose, a finiteness check. Plain
// loops at the target's vector width (core/simd.hpp), allocation-free; outputs never alias inputs.

#include <algorithm>

#include "koop/core/simd.hpp"
#include "koop/tape/tape.hpp"

namespace koop::koopman::small {

using Map = MatMap<double>;
using CMap = ConstMatMap<double>;
/// Views at any address (inside an aligned array, at an offset).
using UMap = Eigen::Map<Matrix<double>>;
using UCMap = Eigen::Map<const Matrix<double>>;

/// Doubles per vector of rows in the kernels below: the target's SIMD width, or 1 without vector types.
#if KOOP_HAVE_VECTOR_TYPES
inline constexpr Index kRowLanes = simd::kLanes<double>;
#else
inline constexpr Index kRowLanes = 1;
#endif

/// n doubles rounded up to whole 64-byte cache lines, so that arrays laid end to end each start on a line.
inline Index lines(Index n) { return (n + 7) / 8 * 8; }

/// The distance in doubles between the k x k matrices S_t and S_{t+1} of a recorded recursion: whole cache lines,
/// and for matrices of a page or more, half a page off a multiple of the page, so that a step's stores into S_t and
/// loads from S_{t+1} at the same (row, column) never share their low 12 address bits (which would stall the loads
/// behind the stores).
inline Index history_stride(Index k) {
  const Index n = lines(k * k);
  if (n * Index(sizeof(double)) < 4096) return n;
  const Index page = 4096 / Index(sizeof(double)), rest = n % page;
  return n + (page / 2 - rest + page) % page;
}

namespace detail {
#if KOOP_HAVE_VECTOR_TYPES
/// Rows r .. r + CH vectors of columns j0 .. j0 + NJ of Y = X B, the CH * NJ sums in registers over X's columns.
template <int CH, int NJ>
inline void product_rows(const double* x, Index ldx, Index r, Index cols, const double* b, Index ldb, double* y,
                         Index ldy, bool add) {
  using V = simd::Vec<double>;
  constexpr Index L = simd::kLanes<double>;
  V acc[CH][NJ] = {};
  if (add)
    for (int h = 0; h < CH; ++h)
      for (int j = 0; j < NJ; ++j) acc[h][j] = simd::load(y + j * ldy + r + L * h);
  for (Index c = 0; c < cols; ++c)
    for (int h = 0; h < CH; ++h) {
      const V xv = simd::load(x + c * ldx + r + L * h);
      for (int j = 0; j < NJ; ++j) acc[h][j] += xv * b[j * ldb + c];
    }
  for (int h = 0; h < CH; ++h)
    for (int j = 0; j < NJ; ++j) simd::store(y + j * ldy + r + L * h, acc[h][j]);
}
#endif

/// Columns j0 .. j0 + NJ of Y = X B: four (else two, else one) vectors of rows at a time, so that up to 4 NJ
/// independent sums hide the multiply-add latency; leftover rows one at a time.
template <int NJ>
inline void right_product_columns(const double* x, Index ldx, Index rows, Index cols, const double* b, Index ldb,
                                  double* y, Index ldy, bool add = false) {
  Index r = 0;
#if KOOP_HAVE_VECTOR_TYPES
  constexpr Index L = simd::kLanes<double>;
  for (; r + 4 * L <= rows; r += 4 * L) product_rows<4, NJ>(x, ldx, r, cols, b, ldb, y, ldy, add);
  for (; r + 2 * L <= rows; r += 2 * L) product_rows<2, NJ>(x, ldx, r, cols, b, ldb, y, ldy, add);
  for (; r + L <= rows; r += L) product_rows<1, NJ>(x, ldx, r, cols, b, ldb, y, ldy, add);
#endif
  for (; r < rows; ++r)
    for (int j = 0; j < NJ; ++j) {
      double sum = add ? y[j * ldy + r] : 0.0;
      for (Index c = 0; c < cols; ++c) sum += x[c * ldx + r] * b[j * ldb + c];
      y[j * ldy + r] = sum;
    }
}
}  // namespace detail

namespace detail {
/// Y = X B (or Y += X B) with every size fixed at compile time: Eigen's unrolled coefficient-based product.
template <int R, int C, int N>
void fixed_product(const double* x, const double* b, double* y, bool add) {
  const Eigen::Map<const Eigen::Matrix<double, R, C>> xm(x);
  const Eigen::Map<const Eigen::Matrix<double, C, N>> bm(b);
  Eigen::Map<Eigen::Matrix<double, R, N>> ym(y);
  if (add)
    ym.noalias() += xm.lazyProduct(bm);
  else
    ym.noalias() = xm.lazyProduct(bm);
}
}  // namespace detail

/// Y = X B (or Y += X B) for up to four columns of B (n <= 4), with any leading dimensions: their sums in
/// registers over one pass through X. Always inlined: called out of line, the products run 10 % slower.
[[gnu::always_inline]] inline void product_columns(const double* x, Index ldx, Index rows, Index cols,
                                                   const double* b, Index ldb, Index n, double* y, Index ldy,
                                                   bool add = false) {
  switch (n) {
    case 1: return detail::right_product_columns<1>(x, ldx, rows, cols, b, ldb, y, ldy, add);
    case 2: return detail::right_product_columns<2>(x, ldx, rows, cols, b, ldb, y, ldy, add);
    case 3: return detail::right_product_columns<3>(x, ldx, rows, cols, b, ldb, y, ldy, add);
    default: return detail::right_product_columns<4>(x, ldx, rows, cols, b, ldb, y, ldy, add);
  }
}

/// The first row product(..., lower = true) forms in column c: the start of the vector of rows that holds the
/// diagonal of c's group of four columns.
inline Index lower_start(Index c) { return c / 4 * 4 / kRowLanes * kRowLanes; }

/// Y = X B (or Y += X B with `add`) for any X (rows x cols) and B (cols x n), all with contiguous columns, Y not
/// aliasing either: four columns of Y at a time (eight at two 512-bit vectors of rows) with their sums in registers
/// over one pass through X. Meant for short columns (up to ~128 rows, where one pass holds a few vectors of rows);
/// no packing. Below one vector of rows, Eigen's coefficient-based product (unrolled at compile-time sizes for 4
/// rows). With `lower`, only the rows from the vector that holds the diagonal down need be formed in each group of
/// four columns (lower_start; a square Y's lower triangle and a few entries above it): the rest of Y is left as it
/// was, or (at 4 rows) formed too.
inline void product(const double* x, Index rows, Index cols, const double* b, Index n, double* y,
                    bool lower = false, bool add = false) {
  constexpr Index L = kRowLanes;
  if (rows == 4 && cols <= 4 && n <= 4) {  // the paper's k 4: sizes fixed at compile time
    switch (cols * 8 + n) {
#define KOOP_FIXED_CASE(C, N) \
  case C * 8 + N: return detail::fixed_product<4, C, N>(x, b, y, add);
      KOOP_FIXED_CASE(1, 1) KOOP_FIXED_CASE(1, 2) KOOP_FIXED_CASE(1, 3) KOOP_FIXED_CASE(1, 4)
      KOOP_FIXED_CASE(2, 1) KOOP_FIXED_CASE(2, 2) KOOP_FIXED_CASE(2, 3) KOOP_FIXED_CASE(2, 4)
      KOOP_FIXED_CASE(3, 1) KOOP_FIXED_CASE(3, 2) KOOP_FIXED_CASE(3, 3) KOOP_FIXED_CASE(3, 4)
      KOOP_FIXED_CASE(4, 1) KOOP_FIXED_CASE(4, 2) KOOP_FIXED_CASE(4, 3) KOOP_FIXED_CASE(4, 4)
#undef KOOP_FIXED_CASE
      default: break;
    }
  }
  if (rows < L) {  // not one vector of rows: Eigen's coefficient-based product
    if (add)
      UMap(y, rows, n).noalias() += UCMap(x, rows, cols).lazyProduct(UCMap(b, cols, n));
    else
      UMap(y, rows, n).noalias() = UCMap(x, rows, cols).lazyProduct(UCMap(b, cols, n));
    return;
  }
  Index j0 = 0;
#if KOOP_HAVE_VECTOR_TYPES && KOOP_SIMD_BYTES == 64
  // Two vectors of rows (k 16 at 512 bits): eight columns at a time, so that 16 independent sums hide the
  // multiply-add latency (four columns, 8 sums, leave the units waiting: 1.06-1.16x at k 16). Not at narrower
  // vectors, which have half the registers to hold them.
  if (rows == 2 * L)
    for (; j0 + 8 <= n; j0 += 8) {
      const Index r0 = lower ? std::min(lower_start(j0), rows) : 0;  // 0, L or rows
      if (r0 == 0)
        detail::product_rows<2, 8>(x, rows, 0, cols, b + j0 * cols, cols, y + j0 * rows, rows, add);
      else if (r0 < rows)
        detail::product_rows<1, 8>(x, rows, r0, cols, b + j0 * cols, cols, y + j0 * rows, rows, add);
    }
#endif
  for (; j0 < n; j0 += 4) {
    const Index r0 = lower ? std::min(lower_start(j0), rows) : 0;
    product_columns(x + r0, rows, rows - r0, cols, b + j0 * cols, cols, std::min<Index>(4, n - j0),
                    y + j0 * rows + r0, rows, add);
  }
}

/// Y += X B for contiguous k x k X and B and Y: product with `add`.
inline void add_product(const double* x, const double* b, Index k, double* y) {
  product(x, k, k, b, k, y, false, true);
}

/// Y += D B^T for the m x m D and k x m B (Y m x k; all contiguous): m-term dot products, no packing.
inline void add_times_transposed(const double* d, Index m, const double* b, Index k, double* y) {
  for (Index c = 0; c < k; ++c)
    for (Index i = 0; i < m; ++i) {
      double sum = 0;
      for (Index j = 0; j < m; ++j) sum += d[j * m + i] * b[j * k + c];
      y[c * m + i] += sum;
    }
}

/// Y += X^T D for the m x k X and m x m D (Y k x m; all contiguous): m-term dot products, no packing.
inline void add_transposed_times(const double* x, Index m, Index k, const double* d, double* y) {
  for (Index j = 0; j < m; ++j)
    for (Index c = 0; c < k; ++c) {
      double sum = 0;
      for (Index i = 0; i < m; ++i) sum += x[c * m + i] * d[j * m + i];
      y[j * k + c] += sum;
    }
}

namespace detail {

template <bool kAdd>
inline void add_minus_product_impl(const double* add, const double* p, const double* g, const double* coef, Index k,
                                   Index m, double* y, Index ldg, Index n, bool lower) {
  for (Index c = 0; c < n; ++c) {
    const double *addc = kAdd ? add + c * k : nullptr, *pc = p + c * k, *cc = coef + c * m;
    double* yc = y + c * k;
    Index r = lower ? std::min(lower_start(c), k) : 0;
#if KOOP_HAVE_VECTOR_TYPES
    using V = simd::Vec<double>;
    constexpr Index L = simd::kLanes<double>;
    for (; r + L <= k; r += L) {
      V sub = {};
      for (Index j = 0; j < m; ++j) sub += simd::load(g + j * ldg + r) * cc[j];
      const V rest = simd::load(pc + r) - sub;
      simd::store(yc + r, kAdd ? simd::load(addc + r) + rest : rest);
    }
#endif
    for (; r < k; ++r) {
      double sub = 0;
      for (Index j = 0; j < m; ++j) sub += g[j * ldg + r] * cc[j];
      yc[r] = kAdd ? addc[r] + (pc[r] - sub) : pc[r] - sub;
    }
  }
}

}  // namespace detail

/// Y = add + (P - G C) for k x n add, P and Y (contiguous columns; n 0 means k), G k x m (columns ldg apart; 0
/// means k) and C m x n (contiguous): y(:, c) = add(:, c) + (p(:, c) - sum_j G(:, j) C(j, c)), the order the
/// composed recursion adds in; a null `add` adds nothing. Y may be P (in place); nothing else may alias. With
/// `lower`, each column from the rows product(..., lower) formed.
inline void add_minus_product(const double* add, const double* p, const double* g, const double* coef, Index k,
                              Index m, double* y, Index ldg = 0, Index n = 0, bool lower = false) {
  if (ldg == 0) ldg = k;
  if (n == 0) n = k;
  if (add)
    detail::add_minus_product_impl<true>(add, p, g, coef, k, m, y, ldg, n, lower);
  else
    detail::add_minus_product_impl<false>(add, p, g, coef, k, m, y, ldg, n, lower);
}

namespace detail {
template <int M>
inline void transpose_tall_impl(const double* __restrict src, Index lds, Index n, double* __restrict dst, Index m) {
  const Index mm = M > 0 ? M : m;
  for (Index c = 0; c < n; ++c)
    for (Index j = 0; j < mm; ++j) dst[c * mm + j] = src[j * lds + c];
}
}  // namespace detail

/// dst := src^T for a tall n x m src (columns lds apart) into the m x n dst with contiguous columns: one pass that
/// writes dst in order, with m fixed at compile time up to 4 so that the interleave vectorises.
inline void transpose_tall(const double* src, Index lds, Index n, double* dst, Index m) {
  switch (m) {
    case 1: return detail::transpose_tall_impl<1>(src, lds, n, dst, m);
    case 2: return detail::transpose_tall_impl<2>(src, lds, n, dst, m);
    case 3: return detail::transpose_tall_impl<3>(src, lds, n, dst, m);
    case 4: return detail::transpose_tall_impl<4>(src, lds, n, dst, m);
    default: return detail::transpose_tall_impl<0>(src, lds, n, dst, m);
  }
}

/// Whether the n doubles at p are all finite (p[i] * 0 is 0 for finite p[i], NaN otherwise; sums of lanes).
inline bool all_finite(const double* p, Index n) {
  Index i = 0;
#if KOOP_HAVE_VECTOR_TYPES
  using V = simd::Vec<double>;
  constexpr Index L = simd::kLanes<double>;
  V zeros = {};
  for (; i + L <= n; i += L) zeros += simd::load(p + i) * 0.0;
  if (simd::sum<double>(zeros) != 0) return false;
#endif
  double zero = 0;
  for (; i < n; ++i) zero += p[i] * 0.0;
  return zero == 0;
}

/// Whether the k x k matrix at a (leading dimension k) is diagonal: every entry off the diagonal exactly zero.
/// Between two neighbouring diagonal entries, at c (k + 1) and (c + 1)(k + 1), lie exactly k entries off the
/// diagonal, in one contiguous run: k - 1 runs, each scanned a vector at a time.
inline bool is_diagonal(const double* a, Index k) {
  for (Index c = 0; c + 1 < k; ++c) {
    const double* run = a + c * (k + 1) + 1;
    Index r = 0;
#if KOOP_HAVE_VECTOR_TYPES
    using V = simd::Vec<double>;
    constexpr Index L = simd::kLanes<double>;
    const V zero = {};
    simd::VecOf<double>::mask nonzero = {};
    for (; r + L <= k; r += L) nonzero |= simd::load(run + r) != zero;  // NaN counts as nonzero
    if (!simd::all_zero(nonzero)) return false;
#endif
    for (; r < k; ++r)
      if (run[r] != 0) return false;
  }
  return true;
}

/// Y = D X for the diagonal of the k x k matrix d (leading dimension k) and a k x n X: each row scaled (the
/// diagonal gathered into `diag`, k doubles of scratch, so that the scaling vectorises).
inline void diagonal_times(const double* d, const double* x, Index k, Index n, double* y, double* diag) {
  for (Index r = 0; r < k; ++r) diag[r] = d[r * (k + 1)];
  for (Index c = 0; c < n; ++c)
    for (Index r = 0; r < k; ++r) y[c * k + r] = diag[r] * x[c * k + r];
}

/// Y := Y (L L^T)^-1 for the m x m lower-triangular L and an n x m Y, in place: cholesky_solve's substitutions on
/// the transpose x = Y^T, column operations of length n that vectorise.
namespace detail {
/// solve_columns with m fixed: a row of x^T at a time through every substitution, the same operations per entry
/// as the column form (rows are independent, so the row loop vectorises).
template <int M>
inline void solve_rows(CMap l, Map xt) {
  const Index n = xt.rows(), ld = xt.outerStride();
  double* x = xt.data();
  double lv[M][M];
  for (int i = 0; i < M; ++i)
    for (int p = 0; p <= i; ++p) lv[i][p] = l(i, p);
  for (Index r = 0; r < n; ++r) {
    double z[M];
    for (int i = 0; i < M; ++i) z[i] = x[i * ld + r];
    for (int i = 0; i < M; ++i) {  // L z = x
      for (int p = 0; p < i; ++p) z[i] -= lv[i][p] * z[p];
      z[i] /= lv[i][i];
    }
    for (int i = M - 1; i >= 0; --i) {  // L^T y = z
      for (int p = i + 1; p < M; ++p) z[i] -= lv[p][i] * z[p];
      z[i] /= lv[i][i];
    }
    for (int i = 0; i < M; ++i) x[i * ld + r] = z[i];
  }
}
}  // namespace detail

inline void solve_columns(CMap l, Map xt) {
  const Index m = l.rows();
  switch (m) {
    case 1: return detail::solve_rows<1>(l, xt);
    case 2: return detail::solve_rows<2>(l, xt);
    case 3: return detail::solve_rows<3>(l, xt);
    case 4: return detail::solve_rows<4>(l, xt);
    default: break;
  }
  for (Index i = 0; i < m; ++i) {  // L z = x
    for (Index p = 0; p < i; ++p) xt.col(i) -= l(i, p) * xt.col(p);
    xt.col(i) /= l(i, i);
  }
  for (Index i = m - 1; i >= 0; --i) {  // L^T y = z
    for (Index p = i + 1; p < m; ++p) xt.col(i) -= l(p, i) * xt.col(p);
    xt.col(i) /= l(i, i);
  }
}

/// x := (L L^T)^-1 x for an m x n x, through xt (n x m scratch): solve_columns on the transpose.
inline void solve_transposed(CMap l, Map x, Map xt) {
  xt = x.transpose();
  solve_columns(l, xt);
  x = xt.transpose();
}

}  // namespace koop::koopman::small
