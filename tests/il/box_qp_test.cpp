// box_qp: the projected-Newton box QP against the optimum found by enumerating active sets, its free set, and
// the unconstrained Newton step when no bound binds.

#include <doctest/doctest.h>

#include <Eigen/Cholesky>

#include "approx.hpp"
#include "koop/il/box_qp.hpp"
#include "ilqr_fixtures.hpp"

using namespace koop;
using namespace koop::il;
using namespace koop::il::test;

namespace {

double objective(const Md& h, const Vd& q, const Vd& x) { return 0.5 * x.dot(h * x) + q.dot(x); }

/// The optimum by enumeration: each coordinate at its lower bound, its upper bound or free (3^m faces), the best
/// feasible stationary point of each face.
Vd brute_force(const Md& h, const Vd& q, const Vd& lo, const Vd& hi) {
  const Index m = q.size();
  int faces = 1;
  for (Index i = 0; i < m; ++i) faces *= 3;
  Vd best;
  double best_f = INFINITY;
  for (int code = 0; code < faces; ++code) {
    Vd x = Vd::Zero(m);
    std::vector<Index> fi;
    int c = code;
    for (Index i = 0; i < m; ++i, c /= 3) {
      if (c % 3 == 0) x[i] = lo[i];
      else if (c % 3 == 1) x[i] = hi[i];
      else fi.push_back(i);
    }
    if (!fi.empty()) {
      const Index nf = static_cast<Index>(fi.size());
      Md hff(nf, nf);
      Vd rhs(nf);
      for (Index a = 0; a < nf; ++a) {
        rhs[a] = -q[fi[a]];
        for (Index i = 0; i < m; ++i)
          if (std::find(fi.begin(), fi.end(), i) == fi.end()) rhs[a] -= h(fi[a], i) * x[i];
        for (Index b = 0; b < nf; ++b) hff(a, b) = h(fi[a], fi[b]);
      }
      const Vd xf = hff.llt().solve(rhs);
      for (Index a = 0; a < nf; ++a) x[fi[a]] = xf[a];
    }
    if (((x - lo).array() < -1e-12).any() || ((x - hi).array() > 1e-12).any()) continue;
    if (const double f = objective(h, q, x); f < best_f) {
      best_f = f;
      best = x;
    }
  }
  return best;
}

}  // namespace

TEST_CASE("box_qp: the optimum of random 3-dimensional box QPs, by enumeration of the faces") {
  Rng rng(2);
  int clamped_seen = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const Md l = rng.normal_matrix<double>(3, 3);
    const Md h = l * l.transpose() + 0.1 * Md::Identity(3, 3);
    const Vd q = rng.normal_matrix<double>(3, 1, 2.0);
    const Vd lo = -rng.uniform_matrix<double>(3, 1, 0.1, 1.0), hi = rng.uniform_matrix<double>(3, 1, 0.1, 1.0);
    Vd x = rng.normal_matrix<double>(3, 1), free(3);
    const BoxQpResult r = box_qp<double>(h, q, lo, hi, x, free);
    CAPTURE(trial);
    CHECK(r.converged);
    const Vd expect = brute_force(h, q, lo, hi);
    CHECK_MAT_NEAR(x, expect, 1e-8);
    // KKT: the gradient vanishes on the free set and points outward on the clamped one.
    const Vd g = h * x + q;
    for (Index i = 0; i < 3; ++i) {
      if (free[i] > 0) {
        CHECK(std::abs(g[i]) <= 1e-8);
      } else {
        ++clamped_seen;
        CHECK(((x[i] == lo[i] && g[i] >= 0) || (x[i] == hi[i] && g[i] <= 0)));
      }
    }
  }
  CHECK(clamped_seen > 100);
}

TEST_CASE("box_qp: with no bound binding it is the Newton step, every coordinate free") {
  const Md h{{2, 0.5}, {0.5, 1}};
  const Vd q{{1, -1}};
  Vd x = Vd::Zero(2), free(2);
  const BoxQpResult r = box_qp<double>(h, q, bound(2, -1e9), bound(2, 1e9), x, free);
  CHECK(r.converged);
  CHECK_MAT_NEAR(x, Vd(-h.llt().solve(q)), 1e-12);
  CHECK(free.minCoeff() == 1);
}

TEST_CASE("box_qp: arguments are checked, naming the argument") {
  const Md h = Md::Identity(2, 2);
  Vd x = Vd::Zero(2), free(2);
  CHECK_THROWS_WITH_AS(box_qp<double>(h, Vd::Zero(3), bound(3, -1), bound(3, 1), x, free),
                       doctest::Contains("box_qp: h must be 3 x 3"), Error);
  CHECK_THROWS_WITH_AS(box_qp<double>(h, Vd::Zero(2), Vd{{1, 0}}, Vd{{0, 0}}, x, free),
                       doctest::Contains("box_qp: lo[0]"), Error);
}
