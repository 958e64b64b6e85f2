#pragma once
// Which matrix product to run at small sizes, for op authors: Eigen's coefficient-based product where one dimension
// is a few entries, its GEMM elsewhere. matmul, affine and the Koopman fit loss choose through it.

#include <type_traits>

#include "koop/core/eigen.hpp"

namespace koop {

/// Whether P Q (P r x c, Q c x n) runs faster coefficient by coefficient than through Eigen's GEMM, whose packing and
/// blocking cost more than the arithmetic when a dimension is a few entries: a short inner dimension (a network's
/// 3 inputs, a latent of 4, one output's adjoint), a latent of 8 times a k x k or k x m matrix, a few result rows
/// over a long inner dimension (X^T dY for up to 8 inputs), or a few result columns of a small product. Measured
/// against Eigen's at 1 to 4096 rows (1.2-4x where chosen). A row-major P (`p_row_major`: a transposed matrix, as
/// in X^T dY) is read across its storage, so coefficient by coefficient only pays for a few rows of it over a long
/// inner dimension; a single row, and outer products of fewer rows than a vector holds, keep GEMM's paths.
inline bool coefficient_product(Index r, Index c, Index n, bool p_row_major) {
  if (r < 2) return false;
  if (p_row_major) return (r <= 4 && c >= 8) || (r <= 8 && c >= 128) || (n <= 3 && c >= 32 && r * c <= 4096);
  return (c <= 4 && r >= 16) || (c <= 8 && n <= 8 && r >= 16 && r <= 1024) || (n <= 3 && r * c <= 4096);
}

/// coefficient_product() for the expression p times a p.cols() x n matrix.
template <class P>
bool coefficient_product(const P& p, Index n) {
  return coefficient_product(p.rows(), p.cols(), n, bool(std::decay_t<P>::IsRowMajor));
}

/// How product_into() writes its result.
enum class Accumulate { Assign, Add, Subtract };

/// y = a b, y += a b or y -= a b, by coefficient_product()'s choice of product; y must not alias a or b.
template <class Y, class A, class B>
void product_into(Y&& y, const A& a, const B& b, Accumulate how = Accumulate::Assign) {
  if (coefficient_product(a, b.cols())) {
    if (how == Accumulate::Assign) y.noalias() = a.lazyProduct(b);
    if (how == Accumulate::Add) y.noalias() += a.lazyProduct(b);
    if (how == Accumulate::Subtract) y.noalias() -= a.lazyProduct(b);
  } else {
    if (how == Accumulate::Assign) y.noalias() = a * b;
    if (how == Accumulate::Add) y.noalias() += a * b;
    if (how == Accumulate::Subtract) y.noalias() -= a * b;
  }
}

}  // namespace koop
