// Ilqr::record: the LQR about an iLQR solution on the tape, with the active set of its control QPs fixed.
//
// In deviations δx = x - x̄, δu = u - ū about the solution (x̄, ū), with d_t = f(x̄_t, ū_t) - x̄_{t+1} (zero in value,
// not in gradient) and g_t = C τ̄_t + c:
//   V_T = C_xx, v_T = C_xx x̄_T + c_x
//   w = v + V d_t
//   Qxx = C_xx + Aᵀ V A,  Quu = C_uu + Bᵀ V B,  Qux = C_ux + Bᵀ V A,  qx = g_x + Aᵀ w,  qu = g_u + Bᵀ w
//   free set F from the box QP on the values; b = the clamped coordinates' offsets to their bounds (constants)
//   [K_F k_F] = -Quu_FF⁻¹ [Qux_F, qu_F + (Quu b)_F],  K = P K_F,  k = P k_F + b   (P selects F)
//   V = sym(Qxx + Quxᵀ K),  v = qx + Quxᵀ k
// then the rollout δu_t = K_t δx_t + k_t, δx_{t+1} = A_t δx_t + B_t δu_t + d_t from δx_0 = x_0 - x̄_0.

#include <fmt/format.h>

#include "koop/il/ilqr.hpp"

namespace koop::il {

namespace {

template <class S>
void check_close(const char* what, const Matrix<S>& tape, const Matrix<S>& solver) {
  const double scale = 1 + static_cast<double>(solver.cwiseAbs().maxCoeff());
  const double diff = static_cast<double>((tape - solver).cwiseAbs().maxCoeff());
  if (!(diff <= 1e-5 * scale))
    throw Error(fmt::format("Ilqr::record: {} differs from the solver's by {} (the values must match)", what, diff));
}

}  // namespace

template <class S>
IlqrTape<S> Ilqr<S>::record(Tape<S>& t, const IlqrSolution<S>& sol, Var<S> x0, Var<S> cost_c, Var<S> cost_vec,
                            bool step_value) {
  const Index n = n_, m = m_, nm = n_ + m_, T = horizon_;
  if (sol.x.rows() != T + 1 || sol.x.cols() != n || sol.u.rows() != T || sol.u.cols() != m)
    throw Error(fmt::format("Ilqr::record: sol must hold (T + 1) x n = {} x {} states and T x m = {} x {} controls",
                            T + 1, n, T, m));
  if (x0.rows() != 1 || x0.cols() != n)
    throw Error(fmt::format("Ilqr::record: x0 must be 1 x n = 1 x {}, got {} x {}", n, x0.rows(), x0.cols()));
  if (cost_c.rows() != nm || cost_c.cols() != nm)
    throw Error(fmt::format("Ilqr::record: cost_c must be {0} x {0}, got {1} x {2}", nm, cost_c.rows(), cost_c.cols()));
  if (cost_vec.rows() != nm || cost_vec.cols() != 1)
    throw Error(fmt::format("Ilqr::record: cost_vec must be {} x 1, got {} x {}", nm, cost_vec.rows(), cost_vec.cols()));
  check_close<S>("x0", x0.value(), sol.x.row(0));
  const Matrix<S> c_value = cost_c.value();
  check_close<S>("cost_c", S(0.5) * (c_value + c_value.transpose()), cost_.C);
  check_close<S>("cost_vec", cost_vec.value(), cost_.c);

  // The dynamics and the cost's gradient at every (x̄_t, ū_t), as functions of the weights and of (C, c).
  Matrix<S> z(T, nm);
  z << sol.x.topRows(T), sol.u;
  const Var<S> zc = t.constant(z);
  typename NnDynamics<S>::Taped dyn = f_.record(t, zc, true);
  const Var<S> defects = dyn.next - t.constant(sol.x.bottomRows(T));
  const Var<S> c = symmetrize(cost_c);
  const Var<S> cxx = slice(c, 0, 0, n, n), cux = slice(c, n, 0, m, n), cuu = slice(c, n, n, m, m);
  const Var<S> grads = matmul(zc, c) + transpose(cost_vec);  // row t: (C τ̄_t + c)ᵀ

  Var<S> v_mat = cxx;
  Var<S> v = matmul(cxx, t.constant(sol.x.row(T).transpose())) + slice(cost_vec, 0, 0, n, 1);
  std::vector<Var<S>> a_t(static_cast<std::size_t>(T)), b_t(a_t.size()), d_t(a_t.size()), gains(a_t.size()),
      ffs(a_t.size());
  IlqrTape<S> out;
  Vec lo(m), hi(m), kq(m), free(m);
  for (Index ti = T - 1; ti >= 0; --ti) {
    const std::size_t i = static_cast<std::size_t>(ti);
    const Var<S> jt = dyn.jacobians[i];  // [A B]^T
    const Var<S> at = slice(jt, 0, 0, n, n), bt = slice(jt, n, 0, m, n);
    const Var<S> a = transpose(at), b = transpose(bt);
    const Var<S> d = transpose(slice(defects, ti, 0, 1, n));
    const Var<S> g = transpose(slice(grads, ti, 0, 1, nm));
    const Var<S> va = matmul(v_mat, a);
    const Var<S> w = v + matmul(v_mat, d);
    const Var<S> qxx = cxx + matmul(at, va);
    const Var<S> quu = cuu + matmul(bt, matmul(v_mat, b));
    const Var<S> qux = cux + matmul(bt, va);
    const Var<S> qx = slice(g, 0, 0, n, 1) + matmul(at, w);
    const Var<S> qu = slice(g, n, 0, m, 1) + matmul(bt, w);

    // The active set of this stage's control QP, read from the values.
    const Matrix<S> quu_v = quu.value();
    const Vec qu_v = qu.value().col(0);
    lo = lo_ - sol.u.row(ti).transpose();
    hi = hi_ - sol.u.row(ti).transpose();
    kq.setZero();
    box_qp<S>(S(0.5) * (quu_v + quu_v.transpose()), qu_v, lo, hi, kq, free, def_.qp);
    std::vector<Index> fi;
    Matrix<S> offset = Matrix<S>::Zero(m, 1);  // the clamped coordinates' steps to their bounds
    for (Index j = 0; j < m; ++j) {
      if (free[j] > S(0)) fi.push_back(j);
      else offset(j, 0) = kq[j];
    }
    const Index nf = static_cast<Index>(fi.size());
    out.free_controls += static_cast<int>(nf);
    Var<S> gain, ff;
    if (nf == 0) {
      gain = t.filled(m, n, S(0));
      ff = t.constant(offset);
    } else {
      const bool shifted = offset.cwiseAbs().maxCoeff() > S(0);
      const Var<S> qu_b = shifted ? qu + matmul(quu, t.constant(offset)) : qu;
      if (nf == m) {
        const Var<S> s = solve_spd(quu, concat({qux, qu_b}, Dim::Cols));
        gain = -slice(s, 0, 0, m, n);
        ff = -slice(s, 0, n, m, 1);
      } else {
        Matrix<S> sel = Matrix<S>::Zero(m, nf);
        for (Index r = 0; r < nf; ++r) sel(fi[static_cast<std::size_t>(r)], r) = S(1);
        const Var<S> p = t.constant(sel), pt = t.constant(sel.transpose());
        const Var<S> s = solve_spd(matmul(pt, matmul(quu, p)), matmul(pt, concat({qux, qu_b}, Dim::Cols)));
        gain = -matmul(p, slice(s, 0, 0, nf, n));
        ff = t.constant(offset) - matmul(p, slice(s, 0, n, nf, 1));
      }
    }
    const Var<S> quxt = transpose(qux);
    v_mat = symmetrize(qxx + matmul(quxt, gain));
    v = qx + matmul(quxt, ff);
    a_t[i] = a;
    b_t[i] = b;
    d_t[i] = d;
    gains[i] = gain;
    ffs[i] = ff;
  }

  // The rollout of the linear model in deviations.
  Var<S> dx = transpose(x0 - t.constant(sol.x.row(0)));
  std::vector<Var<S>> du_rows, dx_rows{transpose(dx)};
  for (Index ti = 0; ti < T; ++ti) {
    const std::size_t i = static_cast<std::size_t>(ti);
    const Var<S> du = matmul(gains[i], dx) + ffs[i];
    dx = matmul(a_t[i], dx) + matmul(b_t[i], du) + d_t[i];
    du_rows.push_back(transpose(du));
    dx_rows.push_back(transpose(dx));
  }
  const Var<S> du_all = concat(du_rows, Dim::Rows), dx_all = concat(dx_rows, Dim::Rows);
  // Without step_value the outputs keep the solution's value and take the step's gradient.
  const Var<S> du_used = step_value ? du_all : du_all - detach(du_all);
  const Var<S> dx_used = step_value ? dx_all : dx_all - detach(dx_all);
  out.u = t.constant(sol.u) + du_used;
  out.x = t.constant(sol.x) + dx_used;
  return out;
}

template IlqrTape<float> Ilqr<float>::record(Tape<float>&, const IlqrSolution<float>&, Var<float>, Var<float>,
                                             Var<float>, bool);
template IlqrTape<double> Ilqr<double>::record(Tape<double>&, const IlqrSolution<double>&, Var<double>, Var<double>,
                                               Var<double>, bool);

}  // namespace koop::il
