#pragma once
// RiccatiSolver's steps with k and m fixed at compile time (internal to riccati.cpp): for the small latents the
// policies ship with (with_fixed_size() lists them) every matrix of a step is a fixed-size Eigen value (unrolled
// products, no loops over runtime sizes), where the general path's loops and views cost several times the
// arithmetic. The same operations as the general path, in the same order where it fixes one (the sums riccati()
// adds, the lower triangle of S_t mirrored, the guarded solves and adjoint guards), and the same record for the
// adjoint.

#include "koop/koopman/riccati_record.hpp"
#include "koop/tape/guarded.hpp"

namespace koop::koopman::riccati_detail {

/// Fixed-size types of one step.
template <int K, int M>
struct Fixed {
  using KK = Eigen::Matrix<double, K, K>;
  using KM = Eigen::Matrix<double, K, M>;
  using MK = Eigen::Matrix<double, M, K>;
  using MM = Eigen::Matrix<double, M, M>;
  using MX = Eigen::Matrix<double, M, K + 1>;
  using KV = Eigen::Matrix<double, K, 1>;
  using MV = Eigen::Matrix<double, M, 1>;
  /// A recorded (64-byte aligned) array as a fixed-size matrix.
  template <class F>
  static Eigen::Map<const F, Eigen::Aligned64> view(CMap c) {
    return Eigen::Map<const F, Eigen::Aligned64>(c.data());
  }
  template <class F>
  static Eigen::Map<F, Eigen::Aligned64> view(Map c) {
    return Eigen::Map<F, Eigen::Aligned64>(c.data());
  }
};

/// The forward steps T - 1 .. 0 into `rec` (S_T, s_T, A and B already recorded), sym(Q) and R given (k x k,
/// m x m). Guard events of the solves go to `inner`'s counters.
template <int K, int M>
void fixed_forward(Recursion& rec, const OpBuilder<double>& inner, CMap qsym_in, CMap r_in) {
  using F = Fixed<K, M>;
  const int T = rec.horizon;
  const typename F::KK A = F::template view<typename F::KK>(CMap(rec.a, K, K)), At = A.transpose();
  const typename F::KM B = F::template view<typename F::KM>(CMap(rec.b, K, M));
  const typename F::KK qsym = F::template view<typename F::KK>(qsym_in);
  const typename F::MM R = F::template view<typename F::MM>(r_in);
  const typename F::KV qg = F::template view<typename F::KV>(rec.s(T));
  GuardStats& ist = inner.guard_stats();
  alignas(64) double m_store[M * M];
  alignas(64) double xt_store[(K + 1) * M];
  for (int s = T - 1; s >= 0; --s) {
    const auto Sn = F::template view<typename F::KK>(rec.S(s + 1));
    const auto sn = F::template view<typename F::KV>(rec.s(s + 1));
    // S_{t+1}^T B: S_{t+1} is exactly symmetric below T, and S_T = Q is read as given.
    const typename F::KM sb = Sn.transpose() * B;
    const typename F::KK sa = Sn * A;
    const typename F::KM btsa_t = At * sb;
    const typename F::MV v = B.transpose() * sn;
    Eigen::Map<typename F::MM, Eigen::Aligned64> m_mat(m_store);
    m_mat = sb.transpose() * B + R;
    Map l = writable(rec.L(s));
    guarded_cholesky<double>(inner, CMap(m_store, M, M), l);
    Eigen::Map<Eigen::Matrix<double, K + 1, M>, Eigen::Aligned64> xt(xt_store);
    xt.template topRows<K>() = btsa_t;  // [K k]^T = M^-1 [B^T S A, v]^T, solved on the columns of the transpose
    xt.template bottomRows<1>() = v.transpose();
    small::solve_columns(CMap(rec.L(s).data(), M, M), Map(xt_store, K + 1, M));
    auto x = F::template view<typename F::MX>(writable(rec.X(s)));
    x = xt.transpose();
    if (small::all_finite(m_store, M * M) && !small::all_finite(x.data(), M * (K + 1))) ++ist.non_finite;
    F::template view<typename F::KK>(writable(rec.SA(s))) = sa;
    F::template view<typename F::MK>(writable(rec.BtS(s))) = sb.transpose();
    F::template view<typename F::MK>(writable(rec.BtSA(s))) = btsa_t.transpose();
    F::template view<typename F::MV>(writable(rec.V(s))) = v;
    // S_s = sym(Q) + (A^T S A - (B^T S A)^T K), its lower triangle mirrored (at T - 1 through A^T sym(Q) A, for
    // a Q that may not be symmetric); s_s = (A^T s - K^T v) + Qg.
    const typename F::MK gain = x.template leftCols<K>();
    typename F::KK upd = At * (s + 1 == T ? typename F::KK(qsym * A) : sa);
    upd = qsym + (upd - btsa_t * gain);
    auto out = F::template view<typename F::KK>(writable(rec.S(s)));
    for (int c = 0; c < K; ++c)
      for (int r = c; r < K; ++r) out(r, c) = out(c, r) = upd(r, c);
    F::template view<typename F::KV>(writable(rec.s(s))) = qg + (At * sn - gain.transpose() * v);
    record_needs(rec, s);
  }
}

/// The adjoint of every step, from the seeds x_bar (m x (k + 1), the adjoint of [K0 k0]), s_mat_bar and s_vec_bar
/// (of S0, s0), adding into the zeroed adjoints of A, B, Q, R and Qg. Guard events go to `inner`'s counters.
template <int K, int M>
void fixed_backward(const Recursion& rec, const OpBuilder<double>& inner, CMap x_bar_seed, CMap s_mat_bar_seed,
                    CMap s_vec_bar_seed, Map a_out, Map b_out, Map q_out, Map r_out, Map qg_out) {
  using F = Fixed<K, M>;
  using KK = typename F::KK;
  using KM = typename F::KM;
  using MK = typename F::MK;
  using MM = typename F::MM;
  using MX = typename F::MX;
  using KV = typename F::KV;
  using MV = typename F::MV;
  const int T = rec.horizon;
  const KK A = F::template view<KK>(CMap(rec.a, K, K)), At = A.transpose();
  const KM B = F::template view<KM>(CMap(rec.b, K, M));
  const KK q_t = F::template view<KK>(rec.S(T)).transpose();  // S_T = Q as given, which need not be symmetric
  KK a_bar = KK::Zero(), at_bar_t = KK::Zero(), q_bar = KK::Zero();
  KM b_bar = KM::Zero(), bt_bar_t = KM::Zero();
  MM r_bar = MM::Zero();
  KV qg_bar = KV::Zero();
  MX x_bar = F::template view<MX>(x_bar_seed);
  KK s_mat_bar = F::template view<KK>(s_mat_bar_seed);
  KV s_vec_bar = F::template view<KV>(s_vec_bar_seed);
  alignas(64) double g_store[M * (K + 1)];
  alignas(64) double gt_store[(K + 1) * M];
  alignas(64) double dm_store[M * M];
  for (int s = 0; s < T; ++s) {
    const auto Snext = F::template view<KK>(rec.S(s + 1));
    const auto snext = F::template view<KV>(rec.s(s + 1));
    const auto sa = F::template view<KK>(rec.SA(s));
    const auto bts = F::template view<MK>(rec.BtS(s));
    const auto btsa = F::template view<MK>(rec.BtSA(s));
    const auto v = F::template view<MV>(rec.V(s));
    const auto x = F::template view<MX>(rec.X(s));
    const MK gain = x.template leftCols<K>();
    if (s > 0) x_bar.setZero();
    KK next_s_mat_bar = KK::Zero(), sa_bar = KK::Zero();
    KV next_s_vec_bar = KV::Zero();
    MK bts_bar = MK::Zero(), btsa_bar = MK::Zero();
    MV v_bar = MV::Zero();
    // s_s = (A^T s - K^T v) + Qg
    if (rec.need_s_vec[s]) {
      if (rec.need_qg) qg_bar += s_vec_bar;
      at_bar_t.noalias() += snext * s_vec_bar.transpose();
      next_s_vec_bar.noalias() += A * s_vec_bar;
      x_bar.template leftCols<K>().noalias() -= v * s_vec_bar.transpose();
      v_bar.noalias() -= gain * s_vec_bar;
    }
    // S_s = sym(Q + (A^T SA - (B^T S A)^T K))
    if (rec.need_s_mat[s]) {
      const KK p_bar = 0.5 * (s_mat_bar + s_mat_bar.transpose());
      if (rec.need_q) q_bar += p_bar;
      at_bar_t.noalias() += sa * p_bar;
      sa_bar.noalias() = A * p_bar;
      btsa_bar.noalias() -= (p_bar * gain.transpose()).transpose();
      x_bar.template leftCols<K>().noalias() -= (p_bar * btsa.transpose()).transpose();
    }
    // [K k] = sym(M)^-1 [B^T S A, B^T s], M = B^T S B + R
    if (rec.need_m[s] || rec.need_y[s]) {
      Eigen::Map<MX, Eigen::Aligned64> g(g_store);
      g = x_bar;
      small::solve_transposed(rec.L(s), Map(g_store, M, K + 1), Map(gt_store, K + 1, M));
      if (rec.need_m[s]) {
        Eigen::Map<MM, Eigen::Aligned64> dm(dm_store);
        dm.noalias() = g * x.transpose();
        for (int i = 0; i < M; ++i) {  // dm := -sym(dm)
          dm(i, i) = -dm(i, i);
          for (int j = i + 1; j < M; ++j) dm(i, j) = dm(j, i) = -0.5 * (dm(i, j) + dm(j, i));
        }
        guard_adjoint<double>(inner, Map(dm_store, M, M));
        if (rec.need_r) r_bar += dm;
        bts_bar.noalias() += dm * B.transpose();
        b_bar.noalias() += bts.transpose() * dm;
      }
      if (rec.need_y[s]) {
        guard_adjoint<double>(inner, Map(g_store, M, K + 1));
        btsa_bar += g.template leftCols<K>();
        v_bar += g.col(K);
      }
    }
    // v = B^T s, B^T S A = B^T SA, B^T S, SA = S A
    bt_bar_t.noalias() += snext * v_bar.transpose();
    next_s_vec_bar.noalias() += B * v_bar;
    bt_bar_t.noalias() += sa * btsa_bar.transpose();
    bt_bar_t.noalias() += Snext * bts_bar.transpose();
    sa_bar.noalias() += B * btsa_bar;
    next_s_mat_bar.noalias() += B * bts_bar;
    next_s_mat_bar.noalias() += sa_bar * At;
    if (s + 1 < T)  // S^T sa_bar, S_{t+1} exactly symmetric below T
      a_bar.noalias() += Snext * sa_bar;
    else
      a_bar.noalias() += q_t * sa_bar;
    s_mat_bar = next_s_mat_bar;
    s_vec_bar = next_s_vec_bar;
  }
  // S_T = Q, s_T = Qg; A^T and B^T were taken once.
  if (rec.need_q) q_bar += s_mat_bar;
  if (rec.need_qg) qg_bar += s_vec_bar;
  F::template view<KK>(a_out) = a_bar + at_bar_t;
  F::template view<KM>(b_out) = b_bar + bt_bar_t;
  F::template view<KK>(q_out) = q_bar;
  F::template view<MM>(r_out) = r_bar;
  F::template view<KV>(qg_out) = qg_bar;
}

/// Calls `f.template operator()<K, M>()` for the sizes with a fixed-size path and returns true, or returns false for
/// any other size. Each size costs seconds of compile time, so only those the shipped policies use: k 4 with m 1
/// (the pendulums and cart-poles) and 2, and k 8 with m 4 (the walker).
template <class Fn>
bool with_fixed_size(Index k, Index m, Fn&& f) {
  if (k == 4 && m == 1) return f.template operator()<4, 1>(), true;
  if (k == 4 && m == 2) return f.template operator()<4, 2>(), true;
  if (k == 8 && m == 4) return f.template operator()<8, 4>(), true;
  return false;
}

}  // namespace koop::koopman::riccati_detail
