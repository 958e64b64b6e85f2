#include "koop/il/box_qp.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

#include <Eigen/Cholesky>
#include <fmt/format.h>

#include "koop/core/error.hpp"

namespace koop::il {

namespace {

using Index = Eigen::Index;

template <class S>
using Mat = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>;

template <class S>
S objective(const Eigen::Ref<const Mat<S>>& h, const Eigen::Ref<const Vector<S>>& q, const Vector<S>& x) {
  return S(0.5) * x.dot(h * x) + q.dot(x);
}

template <class S>
void check_args(const Eigen::Ref<const Mat<S>>& h, const Eigen::Ref<const Vector<S>>& q,
                const Eigen::Ref<const Vector<S>>& lo, const Eigen::Ref<const Vector<S>>& hi, Index xs, Index fs) {
  const Index m = q.size();
  if (h.rows() != m || h.cols() != m)
    throw Error(fmt::format("box_qp: h must be {0} x {0} for q of {0} entries, got {1} x {2}", m, h.rows(), h.cols()));
  if (lo.size() != m || hi.size() != m || xs != m || fs != m)
    throw Error(fmt::format("box_qp: lo, hi, x and free must have {} entries (q's size)", m));
  if (!h.allFinite() || !q.allFinite()) throw Error("box_qp: h and q must be finite");
  for (Index i = 0; i < m; ++i)
    if (!(lo[i] <= hi[i])) throw Error(fmt::format("box_qp: lo[{0}] = {1} must not exceed hi[{0}] = {2}", i, lo[i], hi[i]));
}

}  // namespace

template <class S>
double solve_spd_block(const Eigen::Ref<const Mat<S>>& h, Mat<S>& y) {
  Eigen::LLT<Mat<S>> llt(h);
  if (llt.info() == Eigen::Success && (llt.matrixLLT().diagonal().array() > S(0)).all()) {
    llt.solveInPlace(y);
    return 0;
  }
  const double scale = std::max(1.0, static_cast<double>(h.cwiseAbs().maxCoeff()));
  for (double lambda = 1e-9 * scale;; lambda *= 10) {
    Mat<S> reg = h;
    reg.diagonal().array() += static_cast<S>(lambda);
    llt.compute(reg);
    if (llt.info() == Eigen::Success && (llt.matrixLLT().diagonal().array() > S(0)).all()) {
      llt.solveInPlace(y);
      return lambda;
    }
    if (lambda > 1e12 * scale) throw Error("solve_spd_block: the block stays indefinite after regularisation");
  }
}

template <class S>
BoxQpResult box_qp(const Eigen::Ref<const Mat<S>>& h, const Eigen::Ref<const Vector<S>>& q,
                   const Eigen::Ref<const Vector<S>>& lo, const Eigen::Ref<const Vector<S>>& hi,
                   Eigen::Ref<Vector<S>> x, Eigen::Ref<Vector<S>> free, const BoxQpDef& def) {
  check_args<S>(h, q, lo, hi, x.size(), free.size());
  const Index m = q.size();
  BoxQpResult result;
  Vector<S> xs = x.cwiseMax(lo).cwiseMin(hi);
  if (!xs.allFinite()) xs = Vector<S>::Zero(m).cwiseMax(lo).cwiseMin(hi);
  const S tol = static_cast<S>(def.tolerance) * (S(1) + q.norm());
  auto clamped = [&](const Vector<S>& g, Index i) {
    return (xs[i] <= lo[i] && g[i] > S(0)) || (xs[i] >= hi[i] && g[i] < S(0)) || lo[i] == hi[i];
  };
  std::vector<Index> fi;
  Vector<S> g(m), dx(m), xn(m);
  for (int it = 0; it < def.iterations; ++it) {
    g.noalias() = h * xs;
    g += q;
    fi.clear();
    for (Index i = 0; i < m; ++i)
      if (!clamped(g, i)) fi.push_back(i);
    const Index nf = static_cast<Index>(fi.size());
    S gf = 0;
    for (Index i : fi) gf += g[i] * g[i];
    if (nf == 0 || std::sqrt(gf) <= tol) {
      result.converged = true;
      break;
    }
    Mat<S> hff(nf, nf), step(nf, 1);
    for (Index a = 0; a < nf; ++a) {
      step(a, 0) = -g[fi[a]];
      for (Index b = 0; b < nf; ++b) hff(a, b) = h(fi[a], fi[b]);
    }
    result.regularized = std::max(result.regularized, solve_spd_block<S>(hff, step));
    dx.setZero();
    for (Index a = 0; a < nf; ++a) dx[fi[a]] = step(a, 0);
    // Projected Armijo backtracking along the Newton direction.
    const S f0 = objective<S>(h, q, xs);
    bool accepted = false;
    S s = 1;
    for (int b = 0; b < def.backtracks && !accepted; ++b, s *= S(0.5)) {
      xn = (xs + s * dx).cwiseMax(lo).cwiseMin(hi);
      accepted = objective<S>(h, q, xn) <= f0 + S(0.1) * g.dot(xn - xs);
    }
    if (!accepted) break;
    xs = xn;
    result.iterations = it + 1;
  }
  g.noalias() = h * xs;
  g += q;
  for (Index i = 0; i < m; ++i) free[i] = clamped(g, i) ? S(0) : S(1);
  x = xs;
  return result;
}

template double solve_spd_block<float>(const Eigen::Ref<const Mat<float>>&, Mat<float>&);
template double solve_spd_block<double>(const Eigen::Ref<const Mat<double>>&, Mat<double>&);
template BoxQpResult box_qp<float>(const Eigen::Ref<const Mat<float>>&, const Eigen::Ref<const Vector<float>>&,
                                   const Eigen::Ref<const Vector<float>>&, const Eigen::Ref<const Vector<float>>&,
                                   Eigen::Ref<Vector<float>>, Eigen::Ref<Vector<float>>, const BoxQpDef&);
template BoxQpResult box_qp<double>(const Eigen::Ref<const Mat<double>>&, const Eigen::Ref<const Vector<double>>&,
                                    const Eigen::Ref<const Vector<double>>&, const Eigen::Ref<const Vector<double>>&,
                                    Eigen::Ref<Vector<double>>, Eigen::Ref<Vector<double>>, const BoxQpDef&);

}  // namespace koop::il
