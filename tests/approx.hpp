#pragma once
// Approximate equality for matrices, with the largest difference in the failure message.

#include <Eigen/Core>
#include <doctest/doctest.h>

#include <cmath>
#include <limits>

namespace koop::test {

/// A quiet NaN: fills what a kernel must overwrite, or marks what it must not read.
inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// Largest |a - b| over all elements, or infinity if the shapes differ.
template <class A, class B>
double max_diff(const Eigen::MatrixBase<A>& a, const Eigen::MatrixBase<B>& b) {
  if (a.rows() != b.rows() || a.cols() != b.cols()) return INFINITY;
  if (a.size() == 0) return 0;
  return static_cast<double>((a.template cast<double>() - b.template cast<double>()).cwiseAbs().maxCoeff());
}

}  // namespace koop::test

/// Checks that two matrices have the same shape and differ by at most tol anywhere.
#define CHECK_MAT_NEAR(a, b, tol)                                 \
  do {                                                            \
    const double koop_diff_ = ::koop::test::max_diff((a), (b));   \
    INFO("max |a - b| = " << koop_diff_);                         \
    CHECK(koop_diff_ <= (tol));                                   \
  } while (0)
