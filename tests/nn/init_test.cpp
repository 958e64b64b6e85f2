#include <doctest/doctest.h>

#include "approx.hpp"
#include "koop/nn/init.hpp"

using namespace koop;
using namespace koop::nn;
using Md = Matrix<double>;

TEST_CASE("orthogonal init has orthonormal columns (tall) or rows (wide), scaled by the gain") {
  Rng rng(1);
  Md tall = orthogonal<double>(8, 3, 2.0, rng);
  CHECK_MAT_NEAR(Md(tall.transpose() * tall), Md(4.0 * Md::Identity(3, 3)), 1e-12);
  Md wide = orthogonal<double>(3, 8, 0.5, rng);
  CHECK_MAT_NEAR(Md(wide * wide.transpose()), Md(0.25 * Md::Identity(3, 3)), 1e-12);
  Md square = orthogonal<double>(5, 5, 1.0, rng);
  CHECK_MAT_NEAR(Md(square.transpose() * square), Md(Md::Identity(5, 5)), 1e-12);
}

TEST_CASE("initialisers are fixed by the seed") {
  Rng a(7), b(7), c(8);
  CHECK(orthogonal<float>(4, 4, 1.0, a) == orthogonal<float>(4, 4, 1.0, b));
  CHECK(xavier_uniform<double>(4, 6, 1.0, a) == xavier_uniform<double>(4, 6, 1.0, b));
  CHECK_FALSE(xavier_uniform<double>(4, 6, 1.0, a) == xavier_uniform<double>(4, 6, 1.0, c));
}

TEST_CASE("Xavier-uniform stays within its bound and fills it") {
  Rng rng(2);
  Md w = xavier_uniform<double>(30, 20, 1.0, rng);
  const double bound = std::sqrt(6.0 / 50.0);
  CHECK(w.cwiseAbs().maxCoeff() <= bound);
  CHECK(w.cwiseAbs().maxCoeff() > 0.9 * bound);
  CHECK(std::abs(w.mean()) < 0.05);
}
