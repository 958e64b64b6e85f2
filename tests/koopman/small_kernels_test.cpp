// The dense Riccati node's kernels (koopman/small_kernels.hpp) against Eigen, at the sizes where they change path:
// below, at and above one and two vectors of rows, ragged edges, column groups of four and of eight with a tail.
// Every output starts as NaN, so an entry the kernel should form and does not shows.

#include <doctest/doctest.h>

#include <Eigen/Cholesky>
#include <Eigen/LU>

#include <cmath>
#include <limits>

#include "approx.hpp"
#include "koop/core/rng.hpp"
#include "koop/koopman/small_kernels.hpp"

using namespace koop;
using namespace koop::koopman;
using Md = Matrix<double>;
using koop::test::kNaN;

TEST_CASE("product equals Eigen's product, alone and added, at every row count and column grouping") {
  Rng rng(71);
  for (Index rows : {1, 3, 4, 5, 8, 9, 16, 17, 24, 33, 64, 130})
    for (Index cols : {1, 4, 16})
      for (Index n : {1, 2, 4, 5, 8, 12, 13}) {
        CAPTURE(rows);
        CAPTURE(cols);
        CAPTURE(n);
        const Md x = rng.normal_matrix<double>(rows, cols), b = rng.normal_matrix<double>(cols, n);
        Md y = Md::Constant(rows, n, kNaN);
        small::product(x.data(), rows, cols, b.data(), n, y.data());
        CHECK_MAT_NEAR(y, x * b, 1e-12 * cols);
        const Md before = rng.normal_matrix<double>(rows, n);
        y = before;
        small::product(x.data(), rows, cols, b.data(), n, y.data(), false, true);
        CHECK_MAT_NEAR(y, before + x * b, 1e-12 * cols);
      }
}

TEST_CASE("product with lower forms a square result from the vector that holds each group's diagonal down") {
  Rng rng(72);
  for (Index k : {3, 4, 5, 8, 9, 12, 16, 17, 24, 32, 33, 64}) {
    CAPTURE(k);
    const Md x = rng.normal_matrix<double>(k, k), b = rng.normal_matrix<double>(k, k), expected = x * b;
    Md y = Md::Constant(k, k, kNaN);
    small::product(x.data(), k, k, b.data(), k, y.data(), true);
    for (Index c = 0; c < k; ++c)
      for (Index r = std::min(small::lower_start(c), k); r < k; ++r) {
        CAPTURE(r);
        CAPTURE(c);
        CHECK(std::abs(y(r, c) - expected(r, c)) <= 1e-12 * k);
      }
  }
}

TEST_CASE("add_minus_product, transpose_tall and solve_columns equal their Eigen expressions") {
  Rng rng(73);
  for (Index k : {1, 4, 7, 8, 16, 17, 33})
    for (Index m : {1, 2, 3, 4, 6}) {
      CAPTURE(k);
      CAPTURE(m);
      const Md add = rng.normal_matrix<double>(k, k), p = rng.normal_matrix<double>(k, k),
               g = rng.normal_matrix<double>(k, m), coef = rng.normal_matrix<double>(m, k);
      Md y = Md::Constant(k, k, kNaN);
      small::add_minus_product(add.data(), p.data(), g.data(), coef.data(), k, m, y.data());
      CHECK_MAT_NEAR(y, add + (p - g * coef), 1e-12 * m);

      Md t = Md::Constant(m, k, kNaN);
      small::transpose_tall(g.data(), k, k, t.data(), m);
      CHECK(t == g.transpose());

      const Md f = rng.normal_matrix<double>(m, m);
      const Md spd = f * f.transpose() + Md::Identity(m, m);
      const Md l = spd.llt().matrixL();
      Md xt = rng.normal_matrix<double>(k + 1, m);
      const Md expected = xt * spd.inverse();  // X^T (L L^T)^-1, the solve on the transpose
      small::solve_columns(small::CMap(l.data(), m, m), small::Map(xt.data(), k + 1, m));
      CHECK_MAT_NEAR(xt, expected, 1e-10);
    }
}

TEST_CASE("is_diagonal sees any entry off the diagonal, and NaN there") {
  for (Index k : {1, 2, 7, 8, 9, 16, 17}) {
    CAPTURE(k);
    Md d = Md::Zero(k, k);
    for (Index i = 0; i < k; ++i) d(i, i) = 1.0 + static_cast<double>(i);
    CHECK(small::is_diagonal(d.data(), k));
    for (Index c = 0; c < k; ++c)
      for (Index r = 0; r < k; ++r) {
        if (r == c) continue;
        Md e = d;
        e(r, c) = (r + c) % 2 ? 1e-300 : kNaN;
        CHECK_FALSE(small::is_diagonal(e.data(), k));
      }
  }
}
