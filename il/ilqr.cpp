// The iLQR iterations without a tape: linearise, backward pass with the box QP, rollout with backtracking.

#include "koop/il/ilqr.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Cholesky>
#include <fmt/format.h>

namespace koop::il {

namespace {

void check_def(const IlqrDef& d) {
  if (d.horizon < 1) throw Error(fmt::format("Ilqr: def.horizon must be positive, got {}", d.horizon));
  if (d.iterations < 1) throw Error(fmt::format("Ilqr: def.iterations must be positive, got {}", d.iterations));
  if (!(d.line_search_decay > 0 && d.line_search_decay < 1))
    throw Error(fmt::format("Ilqr: def.line_search_decay must lie in (0, 1), got {}", d.line_search_decay));
  if (d.line_search_steps < 1)
    throw Error(fmt::format("Ilqr: def.line_search_steps must be positive, got {}", d.line_search_steps));
  if (!(d.tolerance >= 0 && std::isfinite(d.tolerance)))
    throw Error(fmt::format("Ilqr: def.tolerance must be finite and non-negative, got {}", d.tolerance));
  if (d.qp.iterations < 1 || d.qp.backtracks < 1)
    throw Error("Ilqr: def.qp.iterations and def.qp.backtracks must be positive");
}

template <class S>
void check_cost(const QuadCost<S>& cost, Index n, Index m) {
  const Index nm = n + m;
  if (cost.C.rows() != nm || cost.C.cols() != nm)
    throw Error(fmt::format("Ilqr: cost.C must be (n + m) x (n + m) = {0} x {0}, got {1} x {2}", nm, cost.C.rows(),
                            cost.C.cols()));
  if (cost.c.rows() != nm || cost.c.cols() != 1)
    throw Error(fmt::format("Ilqr: cost.c must be (n + m) x 1 = {} x 1, got {} x {}", nm, cost.c.rows(), cost.c.cols()));
  if (!cost.C.allFinite() || !cost.c.allFinite()) throw Error("Ilqr: cost.C and cost.c must be finite");
  const double asym = static_cast<double>((cost.C - cost.C.transpose()).cwiseAbs().maxCoeff());
  if (asym > 1e-6 * (1 + static_cast<double>(cost.C.cwiseAbs().maxCoeff())))
    throw Error(fmt::format("Ilqr: cost.C must be symmetric (max |C - C^T| = {})", asym));
  Eigen::LLT<Matrix<S>> llt(cost.C.bottomRightCorner(m, m));
  if (llt.info() != Eigen::Success || !(llt.matrixLLT().diagonal().array() > S(0)).all())
    throw Error("Ilqr: cost.C's control block C_uu must be positive definite");
}

}  // namespace

template <class S>
Ilqr<S>::Ilqr(NnDynamics<S>& dynamics, QuadCost<S> cost, Vec lo, Vec hi, const IlqrDef& def)
    : f_(dynamics), cost_(std::move(cost)), lo_(std::move(lo)), hi_(std::move(hi)), def_(def),
      n_(dynamics.state_dim()), m_(dynamics.action_dim()), horizon_(def.horizon) {
  check_def(def);
  check_cost(cost_, n_, m_);
  cost_.C = S(0.5) * (cost_.C + cost_.C.transpose()).eval();
  if (lo_.size() != m_ || hi_.size() != m_)
    throw Error(fmt::format("Ilqr: lo and hi must have m = {} entries, got {} and {}", m_, lo_.size(), hi_.size()));
  for (Index i = 0; i < m_; ++i)
    if (!(lo_[i] <= hi_[i]))
      throw Error(fmt::format("Ilqr: lo[{0}] = {1} must not exceed hi[{0}] = {2}", i, lo_[i], hi_[i]));
  const Index T = horizon_;
  x_ = Matrix<S>::Zero(n_, T + 1);
  x_new_ = x_;
  u_ = Matrix<S>::Zero(m_, T);
  u_new_ = u_;
  jac_.assign(static_cast<std::size_t>(T), Matrix<S>::Zero(n_, n_ + m_));
  gain_.assign(static_cast<std::size_t>(T), Matrix<S>::Zero(m_, n_));
  ff_.assign(static_cast<std::size_t>(T), Vec::Zero(m_));
}

template <class S>
double Ilqr<S>::cost_of(const Matrix<S>& x, const Matrix<S>& u) const {
  Vec tau(n_ + m_);
  double total = 0;
  for (Index t = 0; t < horizon_; ++t) {
    tau.head(n_) = x.col(t);
    tau.tail(m_) = u.col(t);
    total += static_cast<double>(S(0.5) * tau.dot(cost_.C * tau) + cost_.c.col(0).dot(tau));
  }
  const auto xs = x.col(horizon_);
  total += static_cast<double>(S(0.5) * xs.dot(cost_.C.topLeftCorner(n_, n_) * xs) +
                               cost_.c.topRows(n_).col(0).dot(xs));
  return total;
}

template <class S>
double Ilqr<S>::total_cost(const Matrix<S>& x, const Matrix<S>& u) const {
  if (x.rows() != horizon_ + 1 || x.cols() != n_ || u.rows() != horizon_ || u.cols() != m_)
    throw Error(fmt::format("Ilqr::total_cost: x must be (T + 1) x n = {} x {} and u T x m = {} x {}", horizon_ + 1,
                            n_, horizon_, m_));
  return cost_of(x.transpose(), u.transpose());
}

template <class S>
S Ilqr<S>::rollout(const Eigen::Ref<const Vec>& x0, S alpha) {
  x_new_.col(0) = x0;
  Vec dx(n_), u(m_), next(n_);
  for (Index t = 0; t < horizon_; ++t) {
    const std::size_t i = static_cast<std::size_t>(t);
    dx = x_new_.col(t) - x_.col(t);
    u = u_.col(t) + alpha * ff_[i] + gain_[i] * dx;
    u_new_.col(t) = u.cwiseMax(lo_).cwiseMin(hi_);
    f_.step(x_new_.col(t), u_new_.col(t), next);
    x_new_.col(t + 1) = next;
  }
  return static_cast<S>(cost_of(x_new_, u_new_));
}

template <class S>
void Ilqr<S>::linearize() {
  Vec next(n_);
  for (Index t = 0; t < horizon_; ++t) f_.linearize(x_.col(t), u_.col(t), next, jac_[static_cast<std::size_t>(t)]);
}

template <class S>
S Ilqr<S>::backward() {
  const Index n = n_, m = m_;
  const auto cxx = cost_.C.topLeftCorner(n, n);
  const auto cux = cost_.C.bottomLeftCorner(m, n);
  const auto cuu = cost_.C.bottomRightCorner(m, m);
  Matrix<S> v_mat = cxx;
  Vec v = cxx * x_.col(horizon_) + cost_.c.topRows(n).col(0);
  Vec tau(n + m), g(n + m), free(m), lo(m), hi(m), qx(n), qu(m);
  Matrix<S> qxx(n, n), quu(m, m), qux(m, n), va(n, n), vb(n, m);
  S kmax = 0;
  for (Index t = horizon_ - 1; t >= 0; --t) {
    const std::size_t i = static_cast<std::size_t>(t);
    const auto a = jac_[i].leftCols(n);
    const auto b = jac_[i].rightCols(m);
    tau.head(n) = x_.col(t);
    tau.tail(m) = u_.col(t);
    g.noalias() = cost_.C * tau;
    g += cost_.c.col(0);
    va.noalias() = v_mat * a;
    vb.noalias() = v_mat * b;
    qxx = cxx;
    qxx.noalias() += a.transpose() * va;
    quu = cuu;
    quu.noalias() += b.transpose() * vb;
    quu = S(0.5) * (quu + quu.transpose()).eval();
    qux = cux;
    qux.noalias() += b.transpose() * va;
    qx = g.head(n);
    qx.noalias() += a.transpose() * v;
    qu = g.tail(m);
    qu.noalias() += b.transpose() * v;
    // The control QP in deviations: lo - u_t <= du <= hi - u_t, warm-started from the last iteration's step.
    lo = lo_ - u_.col(t);
    hi = hi_ - u_.col(t);
    Vec& k = ff_[i];
    box_qp<S>(quu, qu, lo, hi, k, free, def_.qp);
    Matrix<S>& gain = gain_[i];
    gain.setZero();
    std::vector<Index> fi;
    for (Index j = 0; j < m; ++j)
      if (free[j] > S(0)) fi.push_back(j);
    if (!fi.empty()) {
      const Index nf = static_cast<Index>(fi.size());
      Matrix<S> hff(nf, nf), rhs(nf, n);
      for (Index r = 0; r < nf; ++r) {
        rhs.row(r) = -qux.row(fi[static_cast<std::size_t>(r)]);
        for (Index c = 0; c < nf; ++c) hff(r, c) = quu(fi[static_cast<std::size_t>(r)], fi[static_cast<std::size_t>(c)]);
      }
      solve_spd_block<S>(hff, rhs);
      for (Index r = 0; r < nf; ++r) gain.row(fi[static_cast<std::size_t>(r)]) = rhs.row(r);
    }
    // V = Qxx + K^T Quu K + K^T Qux + Qux^T K,  v = qx + K^T Quu k + K^T qu + Qux^T k
    const Matrix<S> quu_k = quu * gain;
    v_mat = qxx + gain.transpose() * (quu_k + qux) + qux.transpose() * gain;
    v_mat = S(0.5) * (v_mat + v_mat.transpose()).eval();
    v = qx + gain.transpose() * (quu * k + qu) + qux.transpose() * k;
    kmax = std::max(kmax, k.cwiseAbs().maxCoeff());
  }
  return kmax;
}

template <class S>
IlqrSolution<S> Ilqr<S>::solve(const Eigen::Ref<const Vec>& x0, const Matrix<S>* u_init) {
  if (x0.size() != n_) throw Error(fmt::format("Ilqr::solve: x0 must have n = {} entries, got {}", n_, x0.size()));
  if (!x0.allFinite()) throw Error("Ilqr::solve: x0 must be finite");
  if (u_init) {
    if (u_init->rows() != horizon_ || u_init->cols() != m_)
      throw Error(fmt::format("Ilqr::solve: u_init must be T x m = {} x {}, got {} x {}", horizon_, m_, u_init->rows(),
                              u_init->cols()));
    if (!u_init->allFinite()) throw Error("Ilqr::solve: u_init must be finite");
    u_ = u_init->transpose();
  } else {
    u_.setZero();
  }
  for (Index t = 0; t < horizon_; ++t) u_.col(t) = u_.col(t).cwiseMax(lo_).cwiseMin(hi_);
  for (Vec& k : ff_) k.setZero();
  for (Matrix<S>& k : gain_) k.setZero();
  S cost = rollout(x0, S(0));  // gains are zero: the plain rollout of u
  x_.swap(x_new_);
  u_.swap(u_new_);

  IlqrSolution<S> sol;
  sol.costs.push_back(static_cast<double>(cost));
  const S tol = static_cast<S>(std::max(def_.tolerance, 64.0 * std::numeric_limits<S>::epsilon()));
  for (int it = 1; it <= def_.iterations; ++it) {
    sol.iterations = it;
    linearize();
    const S kmax = backward();
    const bool converged = kmax <= tol * (S(1) + u_.cwiseAbs().maxCoeff());
    if (converged && sol.converged_at < 0) sol.converged_at = it;
    // After a line search that found nothing, every later iteration would repeat it: its rollouts are skipped.
    if (converged || sol.stalled_at > 0) {
      sol.costs.push_back(static_cast<double>(cost));
      if (def_.stop_when_converged) break;
      continue;
    }
    S alpha = 1;
    bool accepted = false;
    for (int s = 0; s < def_.line_search_steps && !accepted; ++s, alpha *= static_cast<S>(def_.line_search_decay)) {
      const S candidate = rollout(x0, alpha);
      ++sol.rollouts;
      if (std::isfinite(candidate) && candidate < cost) {
        cost = candidate;
        x_.swap(x_new_);
        u_.swap(u_new_);
        ++sol.accepted;
        accepted = true;
      }
    }
    sol.costs.push_back(static_cast<double>(cost));
    if (!accepted) {
      sol.stalled_at = it;
      if (def_.stop_when_converged) break;
    }
  }
  sol.x = x_.transpose();
  sol.u = u_.transpose();
  return sol;
}

template class Ilqr<float>;
template class Ilqr<double>;

}  // namespace koop::il
