#include "koop/koopman/riccati.hpp"

#include <cstdint>

#include <fmt/format.h>

#include "koop/koopman/block_kernels.hpp"
#include "koop/koopman/riccati_fixed.hpp"
#include "koop/koopman/riccati_record.hpp"
#include "koop/koopman/small_kernels.hpp"
#include "koop/tape/guarded.hpp"
#include "koop/tape/op_builder.hpp"
#include "koop/tape/products.hpp"

namespace koop::koopman {

namespace {

void check_shapes(Index ar, Index ac, Index br, Index bc, Index qr, Index qc, Index rr, Index rc, Index gr, Index gc,
                  int horizon) {
  if (horizon < 1) throw Error(fmt::format("riccati: horizon {} must be at least 1", horizon));
  const Index k = ar, m = bc;
  if (ac != k || br != k || qr != k || qc != k || rr != m || rc != m || gr != k || gc != 1)
    throw Error(fmt::format("riccati: A {}x{}, B {}x{}, Q {}x{}, R {}x{}, Qg {}x{} do not fit together", ar, ac, br, bc,
                            qr, qc, rr, rc, gr, gc));
}

}  // namespace

template <class S>
Var<S> RiccatiTerms<S>::part(int i) const {
  Var<S>& p = parts_[i];
  if (p.valid() || !from_packed_) return p;  // a stale node reaches slice(), which names the problem
  if (i >= 2 && deferred_ && packed_.valid() && !deferred_->done) {  // the state lives as long as the node
    deferred_->form(deferred_->state);  // rewrites S_0 and s_0 from records it leaves alone: safe to repeat
    deferred_->done = true;
  }
  const Index m = m_, k = packed_.cols() - 1;
  switch (i) {
    case 0: p = slice(packed_, 0, 0, m, k); break;
    case 1: p = slice(packed_, 0, k, m, 1); break;
    case 2: p = slice(packed_, m, 0, k, k); break;
    default: p = slice(packed_, m, k, k, 1); break;
  }
  return p;
}

template <class S>
Var<S> lqr_control(Var<S> z, const RiccatiTerms<S>& terms) {
  const Var<S> y = terms.packed();
  if (!terms.is_packed()) return transpose(terms.k0()) - matmul(z, transpose(terms.K0()));
  OpBuilder<S> t(z);
  t.check(y, "lqr_control");
  const Index m = terms.controls(), k = y.cols() - 1;
  if (z.cols() != k)
    throw Error(fmt::format("lqr_control: latents z are {}x{}, the gains K0 {}x{}", z.rows(), z.cols(), m, k));
  Var<S> u = t.make("lqr_control", z.rows(), m, {z, y});
  MatMap<S> out = t.out(u);
  const auto gain = t.val(y).topLeftCorner(m, k);
  product_into(out, t.val(z), gain.transpose());
  out = -out;
  out.rowwise() += t.val(y).col(k).head(m).transpose();
  return t.rule(u, [z, y, u, m, k](OpBuilder<S>& t) {
    const MatMap<S> u_bar = t.adj(u);
    if (t.needs(z)) product_into(t.adj(z), u_bar, t.val(y).topLeftCorner(m, k), Accumulate::Subtract);
    if (t.needs(y)) {
      MatMap<S> y_bar = t.adj(y);
      product_into(y_bar.topLeftCorner(m, k), u_bar.transpose(), t.val(z), Accumulate::Subtract);
      y_bar.col(k).head(m) += u_bar.colwise().sum().transpose();
    }
  });
}

template <class S>
RiccatiTerms<S> riccati(Var<S> a, Var<S> b, Var<S> q, Var<S> r, Var<S> qg, int horizon) {
  check_shapes(a.rows(), a.cols(), b.rows(), b.cols(), q.rows(), q.cols(), r.rows(), r.cols(), qg.rows(), qg.cols(),
               horizon);
  const Index k = a.rows(), m = b.cols();
  const Var<S> at = transpose(a), bt = transpose(b);
  Var<S> s_mat = q, s_vec = qg;
  Var<S> gain, feedforward;
  for (int t = horizon - 1; t >= 0; --t) {
    Var<S> sa = matmul(s_mat, a);
    Var<S> bts = matmul(bt, s_mat);
    Var<S> btsa = matmul(bt, sa);
    Var<S> bts_vec = matmul(bt, s_vec);
    Var<S> gains = solve_spd(matmul(bts, b) + r, concat({btsa, bts_vec}, Dim::Cols));
    gain = slice(gains, 0, 0, m, k);
    feedforward = slice(gains, 0, k, m, 1);
    s_mat = symmetrize(q + (matmul(at, sa) - matmul(transpose(btsa), gain)));
    s_vec = (matmul(at, s_vec) - matmul(transpose(gain), bts_vec)) + qg;
  }
  return {gain, feedforward, s_mat, s_vec};
}

// ----- RiccatiSolver: the same recursion as one node with a hand-written adjoint -----
//
// Recording ~20 inner nodes per step made the recursion cost far more than its arithmetic at the sizes that
// matter (k 4..64, m 1..4). The solver instead evaluates riccati()'s recursion in plain double loops (the
// register-blocked kernels of small_kernels.hpp; each product in the order that reads memory in sequence, and
// S_t's symmetric update as its lower triangle, mirrored), keeps what the adjoint needs in the caller's arena, and
// differentiates it by hand in reverse. Each guarded solve goes through the same guarded_cholesky / guard_adjoint
// as solve_spd, and a step's solve only guards the adjoints riccati() would have computed (those of M and Y when
// they need gradients), so values and gradients are those of the composed ops to rounding, and guard counters
// the same.

namespace {

using namespace riccati_detail;

/// S_s and s_s of step s from what the step formed: btsa_t = (B^T S A)^T (k x m), xt = [K k]^T ((k + 1) x m), with
/// A^T, sym(Q) (unread when q_entries, a diagonal Q's k entries, is given), k x k scratch sa_first and k scratch v1.
/// With b (B), also sb = S_s B for the next step.
inline void cost_to_go_step(Recursion& rec, int s, CMap atv, CMap qsym, const double* q_entries, double* sa_first,
                            const double* btsa_t, const double* xt, double* v1, const double* b, double* sb) {
  const Index k = rec.k, m = rec.m;
  const int T = rec.horizon;
  const bool full_q = s + 1 == T && !q_entries;
  // S_s = sym(Q + (A^T SA - (B^T S A)^T K)) = sym(Q) + sym(A^T SA - (B^T S A)^T K): the second term is symmetric
  // in exact arithmetic, so only its lower triangle is formed, then mirrored (the mirror also forms S_s B for the
  // next step); at T - 1 through A^T sym(Q) A = sym(A^T Q A), for a Q that may not be symmetric.
  // s_s = (A^T s - K^T v) + Qg, in the order riccati() adds them.
  Map out = writable(rec.S(s));
  // A diagonal Q is symmetric: sym(Q) A = Q A, and sym(Q) adds its diagonal alone (qsym is not formed).
  if (full_q) small::product(qsym.data(), k, k, rec.a, k, sa_first);
  small::product(atv.data(), k, k, full_q ? sa_first : rec.SA(s).data(), k, out.data(), true);
  small::add_minus_product(q_entries ? nullptr : qsym.data(), out.data(), btsa_t, rec.X(s).data(), k, m, out.data(),
                           0, 0, true);
  if (q_entries)
    for (Index i = 0; i < k; ++i) out(i, i) = q_entries[i] + out(i, i);
  blocks::mirror_lower(out, b, m, sb);
  small::product(atv.data(), k, k, rec.s(s + 1).data(), 1, v1);
  small::add_minus_product(rec.s(T).data(), v1, xt, rec.V(s).data(), k, m, writable(rec.s(s)).data(), k + 1, 1);
}

/// The forward steps T - 1 .. 0 for any k and m (see fixed_forward for the arguments), with `q_diagonal` whether
/// S_T = Q is diagonal (then qsym is not read, and need not be formed); with `defer_cost_to_go`, step 0 stops at
/// its gains (form_cost_to_go forms S_0 and s_0 when they are read). Temporaries from inner's arena.
void general_forward(Recursion& rec, const OpBuilder<double>& inner, CMap qsym, CMap R, bool q_diagonal,
                     bool defer_cost_to_go) {
  const Index k = rec.k, m = rec.m;
  const int T = rec.horizon;
  const CMap av(rec.a, k, k), bv(rec.b, k, m);
  Map atv(inner.scratch(k * k), k, k), M(inner.scratch(m * m), m, m);
  atv = av.transpose();
  Map sb(inner.scratch(k * m), k, m), btsa_t(inner.scratch(k * m), k, m), xt(inner.scratch((k + 1) * m), k + 1, m);
  Map sa_first(inner.scratch(k * k), k, k), v1(inner.scratch(k), k, 1);
  double* q_diagonal_entries = inner.scratch(k);
  GuardStats& ist = inner.guard_stats();
  for (int s = T - 1; s >= 0; --s) {
    const CMap Snext = rec.S(s + 1), snext = rec.s(s + 1);
    Map sa = writable(rec.SA(s)), bts = writable(rec.BtS(s)), btsa = writable(rec.BtSA(s)), v = writable(rec.V(s));
    Map l = writable(rec.L(s)), x = writable(rec.X(s));
    // The products of riccati()'s graph, each in the form that reads memory in order: B^T S = (S^T B)^T,
    // (B^T S A)^T = A^T (S^T B), M = (S^T B)^T B + R; S^T = S below T, where S_{t+1} is exactly symmetric.
    // At T - 1 a diagonal Q (the policy's diag(exp(log q))) scales rows; a full one takes sym(Q) A of its own.
    const bool diagonal_q = s + 1 == T && q_diagonal;
    if (diagonal_q)  // S_T = Q diagonal (the policy's diag(exp(log q))): its products scale rows
      small::diagonal_times(Snext.data(), bv.data(), k, m, sb.data(), q_diagonal_entries);
    else if (s + 1 == T)  // S_T = Q as given; below T, sb = S_{t+1} B came with S_{t+1} from its mirror
      for (Index c = 0; c < k; ++c)
        for (Index j = 0; j < m; ++j) sb(c, j) = bv.col(j).dot(Snext.col(c));
    small::transpose_tall(sb.data(), k, k, bts.data(), m);
    if (diagonal_q)
      small::diagonal_times(Snext.data(), av.data(), k, k, sa.data(), q_diagonal_entries);
    else
      small::product(Snext.data(), k, k, av.data(), k, sa.data());
    small::product(atv.data(), k, k, sb.data(), m, btsa_t.data());
    small::transpose_tall(btsa_t.data(), k, k, btsa.data(), m);
    for (Index j = 0; j < m; ++j) {
      v(j) = bv.col(j).dot(snext.col(0));
      for (Index i = 0; i < m; ++i) M(i, j) = sb.col(i).dot(bv.col(j)) + R(i, j);
    }
    guarded_cholesky<double>(inner, CMap(M.data(), m, m), l);
    xt.topRows(k) = btsa_t;  // [K k]^T = M^-1 [B^T S A, v]^T, solved on the columns of the transpose
    xt.row(k) = v.transpose();
    small::solve_columns(CMap(l.data(), m, m), xt);
    small::transpose_tall(xt.data(), k + 1, k + 1, x.data(), m);
    if (small::all_finite(M.data(), m * m) && !small::all_finite(x.data(), x.size())) ++ist.non_finite;
    record_needs(rec, s);
    if (s == 0 && defer_cost_to_go) break;
    cost_to_go_step(rec, s, readonly(atv), qsym, q_diagonal ? q_diagonal_entries : nullptr, sa_first.data(),
                    btsa_t.data(), xt.data(), v1.data(), s > 0 ? bv.data() : nullptr, sb.data());  // no S_0 B
  }
}

template <class S>
void riccati_backward(const Recursion& rec, Var<S> y, Tape<double>& inner_tape, const OpBuilder<S>& t);
template <class S>
void form_cost_to_go(void* state);

}  // namespace

template <class S>
RiccatiTerms<S> RiccatiSolver<S>::operator()(Var<S> a, Var<S> b, Var<S> q, Var<S> r, Var<S> qg, int horizon) {
  OpBuilder<S> t(a);
  const Var<S> outer_in[5] = {a, b, q, r, qg};
  for (const Var<S>& v : outer_in) t.check(v, "riccati");
  check_shapes(a.rows(), a.cols(), b.rows(), b.cols(), q.rows(), q.cols(), r.rows(), r.cols(), qg.rows(), qg.cols(),
               horizon);
  const Index k = a.rows(), m = b.cols();
  const int T = horizon;
  // The inner tape only lends its guard settings, its counters and scratch for the factorisations.
  inner_.reset();
  OpBuilder<double> inner(inner_);
  const GuardStats before = inner.guard_stats();

  Recursion rec;
  rec.k = k;
  rec.m = m;
  rec.horizon = T;
  rec.need_a = t.needs(a);
  rec.need_b = t.needs(b);
  rec.need_q = t.needs(q);
  rec.need_r = t.needs(r);
  rec.need_qg = t.needs(qg);
  using C = DoubleCarver<S>;
  const Index kk = C::round(k * k), km = C::round(k * m), rk = C::round(k), mk = C::round(m * k), rm = C::round(m),
              mm = C::round(m * m), mx = C::round(m * (k + 1));
  const Index total = kk + km + (T + 1) * (small::history_stride(k) + rk) + T * (kk + 2 * mk + rm + mm + mx) +
                      4 * C::round(T + 1);
  C carve(t, total);
  rec.a = carve.take(k * k);
  rec.b = carve.take(k * m);
  rec.s_mat = carve.take((T + 1) * small::history_stride(k));
  rec.s_vec = carve.take((T + 1) * rk);
  rec.sa = carve.take(T * kk);
  rec.bts = carve.take(T * mk);
  rec.btsa = carve.take(T * mk);
  rec.v = carve.take(T * rm);
  rec.l = carve.take(T * mm);
  rec.x = carve.take(T * mx);
  auto flags = [&] { return static_cast<std::uint8_t*>(static_cast<void*>(carve.take((T + 1 + 7) / 8))); };
  rec.need_s_mat = flags();
  rec.need_s_vec = flags();
  rec.need_m = flags();
  rec.need_y = flags();

  Map av(rec.a, k, k), bv(rec.b, k, m);
  av = t.val(a).template cast<double>();
  bv = t.val(b).template cast<double>();
  writable(rec.S(T)) = t.val(q).template cast<double>();
  writable(rec.s(T)) = t.val(qg).template cast<double>();
  Map R(inner.scratch(m * m), m, m), qsym(inner.scratch(k * k), k, k);
  R = t.val(r).template cast<double>();
  rec.need_s_mat[T] = rec.need_q;
  rec.need_s_vec[T] = rec.need_qg;
  // On the general path S_0 and s_0 wait for their first read (a policy reads only the gains, and step 0's update
  // of S is a third of its work); in anomaly mode, which checks every value, they are formed at once.
  bool deferred = false, q_diagonal = false;
  if (!with_fixed_size(k, m, [&]<int K, int M>() {
        blocks::symmetrize(rec.S(T), qsym);
        fixed_forward<K, M>(rec, inner, readonly(qsym), readonly(R));
      })) {
    q_diagonal = small::is_diagonal(rec.S(T).data(), k);  // the policy's diag(exp(log q))
    if (!q_diagonal) blocks::symmetrize(rec.S(T), qsym);
    deferred = !t.tape().anomaly();
    general_forward(rec, inner, readonly(qsym), readonly(R), q_diagonal, deferred);
  }

  GuardStats& st = t.guard_stats();
  const GuardStats& now = inner.guard_stats();
  st.solves += now.solves - before.solves;
  st.regularized += now.regularized - before.regularized;
  st.non_finite += now.non_finite - before.non_finite;
  st.max_lambda = std::max(st.max_lambda, now.max_lambda);
  if (now.regularized > before.regularized) st.last_lambda = now.last_lambda;

  // [K0 k0; S0 s0] as one (m + k) x (k + 1) node; deferred, S0 and s0 are NaN until form_cost_to_go.
  Var<S> y = t.make("riccati", m + k, k + 1, {a, b, q, r, qg});
  MatMap<S> out = t.out(y);
  out.topRows(m) = rec.X(0).template cast<S>();
  write_cost_to_go(rec, y, deferred);
  Tape<double>* inner_tape = &inner_;
  t.rule(y, [rec, y, inner_tape](OpBuilder<S>& t) { riccati_backward(rec, y, *inner_tape, t); });
  if (!deferred) return {y, m};
  return {y, m, defer_cost_to_go(t, CostToGoState<Recursion, S>{rec, y, q_diagonal}, &form_cost_to_go<S>)};
}

namespace {

/// Forms a deferred S_0 and s_0 (a CostToGoState of this node) into the node, as step 0 would have.
template <class S>
void form_cost_to_go(void* state) {
  CostToGoState<Recursion, S>& d = *static_cast<CostToGoState<Recursion, S>*>(state);
  const Index k = d.rec.k;
  const OpBuilder<S> t(d.y);
  const Step0Inputs in = step0_inputs(d.rec, d.q_diagonal, t);
  using C = DoubleCarver<S>;
  C carve(t, 2 * C::round(k * k) + C::round(k));
  Map atv(carve.take(k * k), k, k);
  atv = CMap(d.rec.a, k, k).transpose();
  cost_to_go_step(d.rec, 0, readonly(atv), readonly(in.qsym), in.q_entries, carve.take(k * k), in.btsa_t.data(),
                  in.xt.data(), carve.take(k), nullptr, nullptr);
  write_cost_to_go(d.rec, d.y);
}

/// The adjoint of every step for any k and m (see fixed_backward for the arguments; here the seeds are the running
/// adjoints of K, S and s, updated in place): temporaries from t's arena.
template <class S>
void general_backward(const Recursion& rec, const OpBuilder<double>& inner, const OpBuilder<S>& t, Map x_bar,
                      Map s_mat_bar, Map s_vec_bar, Map a_bar, Map b_bar, Map q_bar, Map r_bar, Map qg_bar) {
  const Index k = rec.k, m = rec.m;
  const int T = rec.horizon;
  using C = DoubleCarver<S>;
  C carve(t, 6 * C::round(k * k) + 3 * C::round(k * m) + 3 * C::round(2 * k * m) + 2 * C::round(m * (k + 1)) +
                 C::round(m * m) + C::round(k) + C::round(m));  // what mat() takes below
  auto mat = [&](Index r, Index c) {
    Map x(carve.take(r * c), r, c);
    x.setZero();
    return x;
  };
  // Adjoints of A reached through A^T and of B through B^T, kept transposed so that their products read memory in
  // order, and of the running S, s.
  Map at_bar_t = mat(k, k), bt_bar_t = mat(k, m);
  Map next_s_mat_bar = mat(k, k), next_s_vec_bar = mat(k, 1);
  Map p_bar = mat(k, k), sa_bar = mat(k, k), bts_bar = mat(m, k), btsa_bar = mat(m, k), v_bar = mat(m, 1);
  Map g = mat(m, k + 1), dm = mat(m, m);
  Map at = mat(k, k), q_t = mat(k, k), kt_and_btsa_t = mat(k, 2 * m), p_times = mat(k, 2 * m),
      bar_t = mat(k, 2 * m), gt = mat(k + 1, m);
  const CMap A(rec.a, k, k), B(rec.b, k, m);
  at = A.transpose();
  q_t = rec.S(T).transpose();  // S_T = Q as given, which need not be symmetric
  for (int s = 0; s < T; ++s) {
    const CMap Snext = rec.S(s + 1), snext = rec.s(s + 1), sa = rec.SA(s), bts = rec.BtS(s), btsa = rec.BtSA(s),
               v = rec.V(s), x = rec.X(s);
    const CMap gain(x.data(), m, k);
    if (s > 0) x_bar.setZero();
    next_s_mat_bar.setZero();
    next_s_vec_bar.setZero();
    sa_bar.setZero();
    bts_bar.setZero();
    btsa_bar.setZero();
    v_bar.setZero();
    // s_s = (A^T s - K^T v) + Qg
    if (rec.need_s_vec[s]) {
      if (rec.need_qg) qg_bar += s_vec_bar;
      at_bar_t.noalias() += snext * s_vec_bar.transpose();
      next_s_vec_bar.noalias() += A * s_vec_bar;
      x_bar.leftCols(k).noalias() -= v * s_vec_bar.transpose();
      v_bar.noalias() -= gain * s_vec_bar;
    }
    // S_s = sym(Q + (A^T SA - (B^T S A)^T K))
    if (rec.need_s_mat[s]) {
      blocks::symmetrize(s_mat_bar, p_bar);
      if (rec.need_q) q_bar += p_bar;
      small::add_product(sa.data(), p_bar.data(), k, at_bar_t.data());  // at_bar += P (S A)^T, P = P^T
      small::product(A.data(), k, k, p_bar.data(), k, sa_bar.data());  // sa_bar += A P (from zero)
      // K P and (B^T S A) P as (P [K^T, (B^T S A)^T])^T: one pass over P
      kt_and_btsa_t.leftCols(m) = gain.transpose();
      kt_and_btsa_t.rightCols(m) = btsa.transpose();
      small::product(p_bar.data(), k, k, kt_and_btsa_t.data(), 2 * m, p_times.data());
      btsa_bar -= p_times.leftCols(m).transpose();
      x_bar.leftCols(k) -= p_times.rightCols(m).transpose();
    }
    // [K k] = sym(M)^-1 [B^T S A, B^T s], M = B^T S B + R
    if (rec.need_m[s] || rec.need_y[s]) {
      g = x_bar;
      small::solve_transposed(rec.L(s), g, gt);
      if (rec.need_m[s]) {
        dm.noalias() = g.lazyProduct(x.transpose());
        for (Index i = 0; i < dm.rows(); ++i) {  // dm := -sym(dm) in place (a temporary would allocate)
          dm(i, i) = -dm(i, i);
          for (Index j = i + 1; j < dm.cols(); ++j) dm(i, j) = dm(j, i) = -0.5 * (dm(i, j) + dm(j, i));
        }
        guard_adjoint<double>(inner, dm);
        if (rec.need_r) r_bar += dm;
        bts_bar.noalias() += dm.lazyProduct(B.transpose());
        b_bar.noalias() += bts.transpose().lazyProduct(dm);
      }
      if (rec.need_y[s]) {
        guard_adjoint<double>(inner, g);
        btsa_bar += g.leftCols(k);
        v_bar += g.col(k);
      }
    }
    // v = B^T s, B^T S A = B^T SA, B^T S, SA = S A
    // (B^T)-bar += v_bar s^T + (B^T S A)-bar (S A)^T + (B^T S)-bar S^T, kept transposed
    bt_bar_t.noalias() += snext * v_bar.transpose();
    next_s_vec_bar.noalias() += B * v_bar;
    bar_t.leftCols(m) = btsa_bar.transpose();
    bar_t.rightCols(m) = bts_bar.transpose();
    small::product(sa.data(), k, k, bar_t.data(), m, bt_bar_t.data(), false, true);
    small::product(Snext.data(), k, k, bar_t.data() + k * m, m, bt_bar_t.data(), false, true);
    small::product(B.data(), k, m, btsa_bar.data(), k, sa_bar.data(), false, true);
    small::product(B.data(), k, m, bts_bar.data(), k, next_s_mat_bar.data(), false, true);
    small::add_product(sa_bar.data(), at.data(), k, next_s_mat_bar.data());
    small::add_product((s + 1 < T ? Snext : CMap(q_t.data(), k, k)).data(), sa_bar.data(), k,
                       a_bar.data());  // S^T sa_bar, S_{t+1} exactly symmetric below T
    s_mat_bar = next_s_mat_bar;
    s_vec_bar = next_s_vec_bar;
  }
  // S_T = Q, s_T = Qg; A^T and B^T were taken once.
  if (rec.need_q) q_bar += s_mat_bar;
  if (rec.need_qg) qg_bar += s_vec_bar;
  a_bar += at_bar_t;
  b_bar += bt_bar_t;
}

template <class S>
void riccati_backward(const Recursion& rec, Var<S> y, Tape<double>& inner_tape, const OpBuilder<S>& t) {
  OpBuilder<double> inner(inner_tape);
  const Index k = rec.k, m = rec.m;
  const GuardStats before = inner.guard_stats();
  using C = DoubleCarver<S>;
  const int T = rec.horizon;
  C carve(t, 3 * C::round(k * k) + C::round(k * m) + C::round(m * (k + 1)) + C::round(m * m) + 2 * C::round(k) +
                 C::round(unseeded_flag_doubles(T)));
  auto mat = [&](Index r, Index c) { return Map(carve.take(r * c), r, c); };
  Map a_bar = mat(k, k), b_bar = mat(k, m), q_bar = mat(k, k), r_bar = mat(m, m), qg_bar = mat(k, 1);
  for (Map* g : {&a_bar, &b_bar, &q_bar, &r_bar, &qg_bar}) g->setZero();
  // The seeds: the adjoints of [K0 k0], S0 and s0.
  Map x_bar = mat(m, k + 1), s_mat_bar = mat(k, k), s_vec_bar = mat(k, 1);
  {
    const MatMap<S> seed = t.adj(y);
    x_bar = seed.topRows(m).template cast<double>();
    s_mat_bar = seed.block(m, 0, k, k).template cast<double>();
    s_vec_bar = seed.block(m, k, k, 1).template cast<double>();
  }
  auto* flags = static_cast<std::uint8_t*>(static_cast<void*>(carve.take(unseeded_flag_doubles(T))));
  const Recursion seeded = without_unseeded_outputs(rec, !s_mat_bar.isZero(0), !s_vec_bar.isZero(0), flags);
  if (!with_fixed_size(k, m, [&]<int K, int M>() {
        fixed_backward<K, M>(seeded, inner, readonly(x_bar), readonly(s_mat_bar), readonly(s_vec_bar), a_bar, b_bar,
                             q_bar, r_bar, qg_bar);
      }))
    general_backward(seeded, inner, t, x_bar, s_mat_bar, s_vec_bar, a_bar, b_bar, q_bar, r_bar, qg_bar);

  GuardStats& st = t.guard_stats();
  st.clipped += inner.guard_stats().clipped - before.clipped;
  st.non_finite += inner.guard_stats().non_finite - before.non_finite;
  const Map* grads[5] = {&a_bar, &b_bar, &q_bar, &r_bar, &qg_bar};
  for (std::uint32_t i = 0; i < 5; ++i) {
    Var<S> in = t.input(y, i);
    if (!t.needs(in)) continue;
    if (!grads[i]->allFinite()) {  // never pass a non-finite adjoint on to the parameters
      ++st.non_finite;
      continue;
    }
    t.adj(in) += grads[i]->template cast<S>();
  }
}

}  // namespace

template class RiccatiTerms<float>;
template class RiccatiTerms<double>;
template Var<float> lqr_control<float>(Var<float>, const RiccatiTerms<float>&);
template Var<double> lqr_control<double>(Var<double>, const RiccatiTerms<double>&);
template RiccatiTerms<float> riccati<float>(Var<float>, Var<float>, Var<float>, Var<float>, Var<float>, int);
template RiccatiTerms<double> riccati<double>(Var<double>, Var<double>, Var<double>, Var<double>, Var<double>, int);
template class RiccatiSolver<float>;
template class RiccatiSolver<double>;

}  // namespace koop::koopman
