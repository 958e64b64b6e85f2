// The block node's lower-triangle kernels (koopman/block_kernels.hpp) against dense products: each reads only what
// it documents of S (its lower triangle and the 8 x 8 diagonal chunks; NaN everywhere else above the diagonal
// would show), and the chunk mirror makes those chunks exactly symmetric.

#include <doctest/doctest.h>

#include <cmath>
#include <limits>

#include "approx.hpp"
#include "koop/core/rng.hpp"
#include "koop/koopman/block_kernels.hpp"

using namespace koop;
using namespace koop::koopman;
using Md = Matrix<double>;
using koop::test::kNaN;

namespace {

/// Whether (r, c) lies above the diagonal but outside every 8 x 8 diagonal chunk.
bool outside_chunks_above(Index r, Index c) { return r < c && r / 8 != c / 8; }

/// A symmetric k x k matrix with NaN above the diagonal outside the chunks, where the kernels must not read.
Md lower_with_chunks(Rng& rng, Index k) {
  const Md x = rng.normal_matrix<double>(k, k);
  Md s = x + x.transpose();
  for (Index c = 0; c < k; ++c)
    for (Index r = 0; r < k; ++r)
      if (outside_chunks_above(r, c)) s(r, c) = kNaN;
  return s;
}

/// The dense symmetric matrix the lower triangle stands for.
Md symmetric_from_lower(const Md& s) {
  Md full = s;
  for (Index c = 0; c < s.cols(); ++c)
    for (Index r = 0; r < c; ++r) full(r, c) = s(c, r);
  return full;
}

// lower_update runs its row chunks outermost at 8, 16, 32, 40 and 64 for m <= 4 (all 2 x 2 blocks, vector types)
const Index kSizes[] = {1, 5, 8, 9, 13, 16, 17, 24, 32, 33, 40, 64, 65, 72};

}  // namespace

TEST_CASE("mirror_diagonal_chunks copies each chunk's lower triangle exactly and touches nothing else") {
  Rng rng(61);
  for (Index k : kSizes) {
    CAPTURE(k);
    const Md before = rng.normal_matrix<double>(k, k);
    Md a = before;
    blocks::mirror_diagonal_chunks(MatMap<double>(a.data(), k, k));
    for (Index c = 0; c < k; ++c)
      for (Index r = 0; r < k; ++r) {
        const bool in_chunk_above = r < c && r / 8 == c / 8;
        CHECK(a(r, c) == (in_chunk_above ? before(c, r) : before(r, c)));
      }
  }
}

TEST_CASE("lower_symmetric_times equals the product with the whole symmetric matrix") {
  Rng rng(62);
  for (Index k : kSizes)
    for (Index m : {1, 2, 3, 5}) {
      CAPTURE(k);
      CAPTURE(m);
      const Md s = lower_with_chunks(rng, k), b = rng.normal_matrix<double>(k, m);
      Md y = Md::Constant(k, m, kNaN);  // every entry must be written
      blocks::lower_symmetric_times(s.data(), k, b.data(), m, y.data());
      CHECK_MAT_NEAR(y, symmetric_from_lower(s) * b, 1e-12 * k);
    }
}

TEST_CASE("lower_update forms A^T S A + add - G coef on the lower triangle and the chunks") {
  Rng rng(63);
  for (Index k : kSizes)
    for (Index m : {1, 2, 3, 5})
      for (int variant = 0; variant < 2; ++variant) {  // a full add, or a diagonal one
        const Index p = std::max<Index>(0, k / 2 - (k % 3 == 0 ? 1 : 0));  // 2 x 2 blocks, some sizes with 1 x 1 too
        CAPTURE(k);
        CAPTURE(m);
        CAPTURE(variant);
        Md compact = rng.normal_matrix<double>(2, k);
        for (Index i = 2 * p; i < k; ++i) compact(1, i) = 0;
        const blocks::BlockMatrix a{compact.data(), k, p};
        Md alpha(k, 1), beta(k, 1);
        const blocks::RowForm at{alpha.data(), beta.data(), k, p};
        blocks::fill_row_form(a, true, at);
        Md dense_a = Md::Zero(k, k);  // A from its blocks: column c of a 2 x 2 block holds A(base.., c)
        for (Index c = 0; c < k; ++c) {
          const Index base = c < 2 * p ? c - c % 2 : c;
          dense_a(base, c) = compact(0, c);
          if (c < 2 * p) dense_a(base + 1, c) = compact(1, c);
        }
        const Md s = lower_with_chunks(rng, k), g = rng.normal_matrix<double>(k, m),
                 coef = rng.normal_matrix<double>(m, k), add = rng.normal_matrix<double>(k, k),
                 diag = rng.normal_matrix<double>(k, 1);
        Md y = Md::Constant(k, k, kNaN);
        Md expected = dense_a.transpose() * symmetric_from_lower(s) * dense_a - g * coef;
        if (variant == 0) {
          blocks::lower_update(a, at, s.data(), add.data(), nullptr, g.data(), coef.data(), m, y.data());
          expected += add;
        } else {
          blocks::lower_update(a, at, s.data(), nullptr, diag.data(), g.data(), coef.data(), m, y.data());
          expected += Md(diag.asDiagonal());
        }
        for (Index c = 0; c < k; ++c)
          for (Index r = 0; r < k; ++r)
            if (!outside_chunks_above(r, c)) CHECK(std::abs(y(r, c) - expected(r, c)) <= 1e-12 * k);
      }
}
