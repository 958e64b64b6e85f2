#include "koop/koopman/riccati_blocks.hpp"

#include <algorithm>
#include <cstdint>
#include <utility>

#include <fmt/format.h>

#include "koop/koopman/block_diagonal.hpp"
#include "koop/koopman/block_kernels.hpp"
#include "koop/koopman/riccati_record.hpp"
#include "koop/koopman/small_kernels.hpp"
#include "koop/tape/guarded.hpp"
#include "koop/tape/op_builder.hpp"

// The forward pass is RiccatiSolver's with A's products replaced by block kernels: (B^T S A)^T = A^T (S B) as row
// operations, and A^T S A = A^T (S A) one block column of S at a time, together with sym(Q) and (B^T S A)^T K,
// for the lower triangle only (the sum is symmetric in exact arithmetic, and sym(A^T Q A) = A^T sym(Q) A covers a
// non-symmetric S_T = Q; a diagonal Q adds its diagonal only). S_t stays lower, with its 8 x 8 diagonal chunks
// mirrored (all the next step reads above the diagonal), and S_t B comes from the lower triangle; the backward pass
// mirrors each S_t whole before it reads it, and the output S_0 is mirrored at the end. The backward pass is
// RiccatiSolver's adjoint with A-bar kept on A's pattern only. Where the dense node forms a_bar += S^T (A P + B Y)
// and at_bar += P (S A)^T (P the symmetrised S-bar, Y the adjoint of B^T S A), this node forms
//   S-bar_{t+1} += A P A^T + B (bts_bar + Y A^T),   A-bar += pattern(s s-bar^T + (S + S^T) A P + (B^T S)^T Y),
// the last as dot products of length k per pattern entry (a 2 x 2 block's four in one pass at 16 to 128 rows).
// S_t is exactly symmetric for t < T, so S + S^T = 2 S there; S_T = Q is taken as given.

namespace koop::koopman {

namespace {

using blocks::BlockMatrix;
using blocks::CMap;
using blocks::Map;
using riccati_detail::writable;
using small::all_finite;
using small::lines;
using small::solve_columns;
using small::solve_transposed;
using small::transpose_tall;

/// n doubles of the caller's arena, 64-byte aligned.
template <class S>
double* doubles(const OpBuilder<S>& t, Index n) {
  static_assert(sizeof(double) % sizeof(S) == 0);
  return static_cast<double*>(static_cast<void*>(t.scratch(n * Index(sizeof(double) / sizeof(S)))));
}

/// What one call recorded for the backward pass.
struct BlockRecursion {
  Index k = 0, m = 0, pairs = 0;
  int horizon = 0;
  bool need_a = false, need_b = false, need_q = false, need_r = false, need_qg = false;
  double *a = nullptr, *b = nullptr;          // compact 2 x k blocks, B k x m
  double *row_a = nullptr, *row_at = nullptr;  // RowForm coefficients of A and A^T (alpha then beta, 2k each)
  double *s_mat = nullptr, *s_vec = nullptr;  // S_t, s_t for t = 0..T
  double *bts = nullptr, *btsa = nullptr, *v = nullptr, *l = nullptr, *x = nullptr;  // per step
  std::uint8_t *need_s_mat = nullptr, *need_s_vec = nullptr, *need_m = nullptr, *need_y = nullptr;

  BlockMatrix A() const { return {a, k, pairs}; }
  blocks::RowForm rows_of_a() const { return {row_a, row_a + k, k, pairs}; }
  blocks::RowForm rows_of_at() const { return {row_at, row_at + k, k, pairs}; }
  CMap S(int t) const { return CMap(s_mat + t * small::history_stride(k), k, k); }
  CMap s(int t) const { return CMap(s_vec + t * lines(k), k, 1); }
  CMap BtS(int t) const { return CMap(bts + t * lines(m * k), m, k); }
  CMap BtSA(int t) const { return CMap(btsa + t * lines(m * k), m, k); }
  CMap V(int t) const { return CMap(v + t * lines(m), m, 1); }
  CMap L(int t) const { return CMap(l + t * lines(m * m), m, m); }
  CMap X(int t) const { return CMap(x + t * lines(m * (k + 1)), m, k + 1); }
};

void check_shapes(Index k, Index br, Index bc, Index qr, Index qc, Index rr, Index rc, Index gr, Index gc,
                  int horizon) {
  if (horizon < 1) throw Error(fmt::format("block_riccati: horizon {} must be at least 1", horizon));
  const Index m = bc;
  if (br != k || qr != k || qc != k || rr != m || rc != m || gr != k || gc != 1)
    throw Error(fmt::format("block_riccati: A {}x{} (compact 2x{}), B {}x{}, Q {}x{}, R {}x{}, Qg {}x{} do not fit "
                            "together",
                            k, k, k, br, bc, qr, qc, rr, rc, gr, gc));
}

template <class S>
void block_riccati_backward(const BlockRecursion& rec, Var<S> y, Tape<double>& inner_tape, const OpBuilder<S>& t);
void cost_to_go_lower(BlockRecursion& rec, int s, const double* qsym, const double* q_entries, const double* btsa_t,
                      const double* xt);
template <class S>
void form_block_cost_to_go(void* state);

}  // namespace

template <class S>
RiccatiTerms<S> BlockRiccatiSolver<S>::operator()(Var<S> blocks, Index pairs, Var<S> b, Var<S> q, Var<S> r,
                                                  Var<S> qg, int horizon) {
  OpBuilder<S> t(blocks);
  const Var<S> outer_in[5] = {blocks, b, q, r, qg};
  for (const Var<S>& v : outer_in) t.check(v, "block_riccati");
  check_block_layout("block_riccati", blocks.rows(), blocks.cols(), pairs);
  const Index k = blocks.cols(), m = b.cols();
  check_shapes(k, b.rows(), b.cols(), q.rows(), q.cols(), r.rows(), r.cols(), qg.rows(), qg.cols(), horizon);
  const int T = horizon;
  inner_.reset();
  OpBuilder<double> inner(inner_);
  const GuardStats before = inner.guard_stats();

  BlockRecursion rec;
  rec.k = k;
  rec.m = m;
  rec.pairs = pairs;
  rec.horizon = T;
  rec.need_a = t.needs(blocks);
  rec.need_b = t.needs(b);
  rec.need_q = t.needs(q);
  rec.need_r = t.needs(r);
  rec.need_qg = t.needs(qg);
  rec.a = doubles(t, 2 * k);
  rec.b = doubles(t, k * m);
  rec.row_a = doubles(t, 2 * k);
  rec.row_at = doubles(t, 2 * k);
  rec.s_mat = doubles(t, (T + 1) * small::history_stride(k));
  rec.s_vec = doubles(t, (T + 1) * lines(k));
  rec.bts = doubles(t, T * lines(m * k));
  rec.btsa = doubles(t, T * lines(m * k));
  rec.v = doubles(t, T * lines(m));
  rec.l = doubles(t, T * lines(m * m));
  rec.x = doubles(t, T * lines(m * (k + 1)));
  auto flags = [&] { return static_cast<std::uint8_t*>(static_cast<void*>(doubles(t, (T + 1 + 7) / 8))); };
  rec.need_s_mat = flags();
  rec.need_s_vec = flags();
  rec.need_m = flags();
  rec.need_y = flags();

  Map(rec.a, 2, k) = t.val(blocks).template cast<double>();
  Map bv(rec.b, k, m), btv(inner.scratch(m * k), m, k);
  bv = t.val(b).template cast<double>();
  btv = bv.transpose();
  const BlockMatrix A = rec.A();
  blocks::fill_row_form(A, false, rec.rows_of_a());
  blocks::fill_row_form(A, true, rec.rows_of_at());
  const blocks::RowForm AT = rec.rows_of_at();
  writable(rec.S(T)) = t.val(q).template cast<double>();
  writable(rec.s(T)) = t.val(qg).template cast<double>();
  const CMap Q = rec.S(T);
  Map R(inner.scratch(m * m), m, m), M(inner.scratch(m * m), m, m);
  R = t.val(r).template cast<double>();
  Map qsym(inner.scratch(k * k), k, k), q_entries(inner.scratch(k), k, 1), btsa_t(inner.scratch(k * m), k, m);
  Map sb(inner.scratch(k * m), k, m);
  Map xt(inner.scratch((k + 1) * m), k + 1, m);
  // The policy's Q is diag(exp(log q)): then each step adds k entries of it (q_entries, gathered at T - 1), not
  // k x k, and sym(Q) = Q.
  const bool q_diagonal = small::is_diagonal(Q.data(), k);
  if (!q_diagonal) blocks::symmetrize(Q, qsym);  // sym(Q + X) = sym(Q) + sym(X), and A^T sym(Q) A = sym(A^T Q A)

  rec.need_s_mat[T] = rec.need_q;
  rec.need_s_vec[T] = rec.need_qg;
  // S_0 and s_0 wait for their first read, as in the dense node (anomaly mode forms them at once).
  const bool deferred = !t.tape().anomaly();
  GuardStats& ist = inner.guard_stats();
  for (int s = T - 1; s >= 0; --s) {
    const CMap Snext = rec.S(s + 1), snext = rec.s(s + 1);
    Map bts = writable(rec.BtS(s)), btsa = writable(rec.BtSA(s)), v = writable(rec.V(s));
    Map l = writable(rec.L(s)), x = writable(rec.X(s));
    if (s + 1 < T) {  // sb = S_{t+1} B came with S_{t+1} (below); B^T S = sb^T, S_{t+1} being exactly symmetric
    } else if (q_diagonal) {  // S_T = Q diagonal: B^T Q = (Q B)^T, rows of B scaled; Q's diagonal to q_entries
      small::diagonal_times(Snext.data(), bv.data(), k, m, sb.data(), q_entries.data());
    } else {  // S_T = Q as given
      for (Index c = 0; c < k; ++c)
        for (Index j = 0; j < m; ++j) sb(c, j) = bv.col(j).dot(Snext.col(c));
    }
    transpose_tall(sb.data(), k, k, bts.data(), m);
    for (Index j = 0; j < m; ++j) {  // (B^T S A)^T = A^T (B^T S)^T, a row operation per column; v = B^T s
      blocks::apply_rows(AT, sb.col(j).data(), btsa_t.col(j).data());
      v(j) = bv.col(j).dot(snext.col(0));
      for (Index i = 0; i < m; ++i) M(i, j) = sb.col(i).dot(bv.col(j)) + R(i, j);  // M = B^T S B + R
    }
    transpose_tall(btsa_t.data(), k, k, btsa.data(), m);
    guarded_cholesky<double>(inner, CMap(M.data(), m, m), l);
    xt.topRows(k) = btsa_t;  // [K k]^T = [B^T S A, v]^T M^-1, solved on the columns of the transpose
    xt.row(k) = v.transpose();
    solve_columns(CMap(l.data(), m, m), xt);
    transpose_tall(xt.data(), k + 1, k + 1, x.data(), m);
    if (all_finite(M.data(), m * m) && !all_finite(x.data(), x.size())) ++ist.non_finite;
    riccati_detail::record_needs(rec, s);  // as riccati()'s graph on the dense A
    if (s == 0 && deferred) break;
    // S_s = sym(Q) + sym(A^T S A - (B^T S A)^T K), s_s = (A^T s - K^T B^T s) + Qg. The second term is symmetric
    // in exact arithmetic, so only its lower triangle is formed (from the row chunk that holds the diagonal): one
    // pass over a block column of S at a time, S A, then A^T (S A), sym(Q) (a diagonal Q: its diagonal) and
    // (B^T S A)^T K.
    cost_to_go_lower(rec, s, q_diagonal ? nullptr : qsym.data(), q_diagonal ? q_entries.data() : nullptr,
                     btsa_t.data(), xt.data());
    // S_t is left lower (with the diagonal chunks the next step reads) until the output or the backward pass needs
    // it whole: a full mirror every step costs a third of the step. The chunks' upper entries were formed too,
    // equal to the mirrored ones to rounding; mirroring them keeps S_t exactly symmetric, so that every step is a
    // function of the lower triangle alone. sb = S_t B for the next step from the lower triangle; after step 0
    // only the output S_0, mirrored whole below (or by form_block_cost_to_go).
    if (s > 0) {
      Map out = writable(rec.S(s));
      blocks::mirror_diagonal_chunks(out);
      blocks::lower_symmetric_times(out.data(), k, bv.data(), m, sb.data());
    }
  }

  GuardStats& st = t.guard_stats();
  const GuardStats& now = inner.guard_stats();
  st.solves += now.solves - before.solves;
  st.regularized += now.regularized - before.regularized;
  st.non_finite += now.non_finite - before.non_finite;
  st.max_lambda = std::max(st.max_lambda, now.max_lambda);
  if (now.regularized > before.regularized) st.last_lambda = now.last_lambda;

  Var<S> y = t.make("block_riccati", m + k, k + 1, {blocks, b, q, r, qg});
  MatMap<S> out = t.out(y);
  out.topRows(m) = rec.X(0).template cast<S>();
  if (!deferred) blocks::mirror_lower(writable(rec.S(0)));  // the output S_0 whole
  riccati_detail::write_cost_to_go(rec, y, deferred);
  Tape<double>* inner_tape = &inner_;
  t.rule(y, [rec, y, inner_tape](OpBuilder<S>& t) { block_riccati_backward(rec, y, *inner_tape, t); });
  if (!deferred) return {y, m};
  using State = riccati_detail::CostToGoState<BlockRecursion, S>;
  return {y, m, riccati_detail::defer_cost_to_go(t, State{rec, y, q_diagonal}, &form_block_cost_to_go<S>)};
}

namespace {

/// S_s (its lower triangle, and the diagonal chunks) and s_s of step s from what the step formed: sym(Q) (null for
/// a diagonal Q, whose k entries q_entries then are), btsa_t = (B^T S A)^T (k x m), xt = [K k]^T ((k + 1) x m).
void cost_to_go_lower(BlockRecursion& rec, int s, const double* qsym, const double* q_entries,
                      const double* btsa_t, const double* xt) {
  const Index k = rec.k, m = rec.m;
  const int T = rec.horizon;
  const double* s_read = s + 1 < T || !qsym ? rec.S(s + 1).data() : qsym;
  blocks::lower_update(rec.A(), rec.rows_of_at(), s_read, qsym, q_entries, btsa_t, rec.X(s).data(), m,
                       writable(rec.S(s)).data());
  blocks::apply_rows(rec.rows_of_at(), rec.s(s + 1).data(), writable(rec.s(s)).data(), rec.s(T).data(), xt, k + 1,
                     rec.V(s).data(), m);
}

/// Forms a deferred S_0 and s_0 (a CostToGoState of this node) into the node, as step 0 would have.
template <class S>
void form_block_cost_to_go(void* state) {
  auto& d = *static_cast<riccati_detail::CostToGoState<BlockRecursion, S>*>(state);
  const riccati_detail::Step0Inputs in = riccati_detail::step0_inputs(d.rec, d.q_diagonal, OpBuilder<S>(d.y));
  cost_to_go_lower(d.rec, 0, d.q_diagonal ? nullptr : in.qsym.data(), in.q_entries, in.btsa_t.data(), in.xt.data());
  blocks::mirror_lower(writable(d.rec.S(0)));  // S_0 whole
  riccati_detail::write_cost_to_go(d.rec, d.y);
}

template <class S>
void block_riccati_backward(const BlockRecursion& recorded, Var<S> y, Tape<double>& inner_tape,
                            const OpBuilder<S>& t) {
  OpBuilder<double> inner(inner_tape);
  const Index k = recorded.k, m = recorded.m;
  const int T = recorded.horizon;
  const GuardStats before = inner.guard_stats();
  auto mat = [&](Index r, Index c) {
    Map x(doubles(t, r * c), r, c);
    x.setZero();
    return x;
  };
  Map a_bar = mat(2, k), b_bar = mat(k, m), bt_bar = mat(m, k), q_bar = mat(k, k), r_bar = mat(m, m);
  Map qg_bar = mat(k, 1), s_vec_bar = mat(k, 1), next_s_vec_bar = mat(k, 1);
  Map p_bar = mat(k, k), w = mat(k, k), q_t = mat(k, k), ak = mat(k, 1);
  Map bts_bar = mat(m, k), bts_bar_t = mat(k, m), btsa_bar = mat(m, k), y_at = mat(m, k), v_bar = mat(m, 1);
  Map x_bar = mat(m, k + 1), g = mat(m, k + 1), gt = mat(k + 1, m), dm = mat(m, m), kt_and_btsa_t = mat(k, 2 * m),
      p_times = mat(k, 2 * m);
  // S-bar of the step being differentiated and of the next; swapped at the end of each step.
  double* s_mat_bar = mat(k, k).data();
  double* next_s_mat_bar = mat(k, k).data();
  {
    const MatMap<S> seed = t.adj(y);
    x_bar = seed.topRows(m).template cast<double>();
    Map(s_mat_bar, k, k) = seed.block(m, 0, k, k).template cast<double>();
    s_vec_bar = seed.block(m, k, k, 1).template cast<double>();
  }
  auto* flags = static_cast<std::uint8_t*>(static_cast<void*>(doubles(t, riccati_detail::unseeded_flag_doubles(T))));
  const BlockRecursion rec =
      riccati_detail::without_unseeded_outputs(recorded, !Map(s_mat_bar, k, k).isZero(0), !s_vec_bar.isZero(0), flags);
  const BlockMatrix A = rec.A();
  const blocks::RowForm rows_a = rec.rows_of_a();
  const CMap B(rec.b, k, m);
  for (int s = 0; s < T; ++s) {
    const CMap Snext = rec.S(s + 1), snext = rec.s(s + 1), bts = rec.BtS(s), btsa = rec.BtSA(s), v = rec.V(s),
               x = rec.X(s);
    const CMap gain(x.data(), m, k);
    const Map sbar(s_mat_bar, k, k);
    Map nbar(next_s_mat_bar, k, k);
    const bool symmetric_next = s + 1 < T;  // S_{t+1} is exactly symmetric below T; S_T = Q is taken as given
    if (symmetric_next) blocks::mirror_lower(writable(Snext));  // the forward pass left it lower
    if (s > 0) x_bar.setZero();
    next_s_vec_bar.setZero();
    bts_bar.setZero();
    btsa_bar.setZero();
    v_bar.setZero();
    // s_s = (A^T s - K^T v) + Qg
    if (rec.need_s_vec[s]) {
      if (rec.need_qg) qg_bar += s_vec_bar;
      if (rec.need_a) blocks::pattern_outer(A, snext, s_vec_bar, 1.0, a_bar);
      blocks::apply_rows(rows_a, s_vec_bar.data(), ak.data());
      next_s_vec_bar += ak;
      x_bar.leftCols(k).noalias() -= v * s_vec_bar.transpose();
      v_bar.noalias() -= gain * s_vec_bar;
    }
    // S_s = sym(Q + (A^T S A - (B^T S A)^T K)): with P = sym(S-bar_s), S-bar_{t+1} = A P A^T + ..., and
    // (B^T S A)-bar -= K P, X-bar -= (B^T S A) P, one pass over P's columns.
    if (rec.need_s_mat[s]) {
      blocks::symmetrize(sbar, p_bar);
      if (rec.need_q) q_bar += p_bar;
      for (Index c = 0; c < k; ++c) blocks::apply_rows(rows_a, p_bar.col(c).data(), w.col(c).data());  // A P
      if (rec.need_a) {
        if (symmetric_next) {
          blocks::pattern_dot(A, Snext, w, 2.0, a_bar);
        } else {  // (Q + Q^T) A P
          q_t = Snext.transpose();
          blocks::pattern_dot(A, Snext, w, 1.0, a_bar);
          blocks::pattern_dot(A, q_t, w, 1.0, a_bar);
        }
      }
      // K P and (B^T S A) P as (P [K^T, (B^T S A)^T])^T for the exactly symmetric P: one pass over P.
      kt_and_btsa_t.leftCols(m) = gain.transpose();
      kt_and_btsa_t.rightCols(m) = btsa.transpose();
      blocks::symmetric_times(p_bar, kt_and_btsa_t, p_times);
      btsa_bar -= p_times.leftCols(m).transpose();
      x_bar.leftCols(k) -= p_times.rightCols(m).transpose();
    }
    // [K k] = sym(M)^-1 [B^T S A, B^T s], M = B^T S B + R
    if (rec.need_m[s] || rec.need_y[s]) {
      g = x_bar;
      solve_transposed(rec.L(s), g, gt);
      if (rec.need_m[s]) {
        dm.noalias() = g * x.transpose();
        for (Index j = 0; j < m; ++j)  // dm := -sym(dm), in place
          for (Index i = 0; i <= j; ++i) dm(i, j) = dm(j, i) = -0.5 * (dm(i, j) + dm(j, i));
        guard_adjoint<double>(inner, dm);
        if (rec.need_r) r_bar += dm;
        small::add_times_transposed(dm.data(), m, B.data(), k, bts_bar.data());
        small::add_transposed_times(bts.data(), m, k, dm.data(), b_bar.data());
      }
      if (rec.need_y[s]) {
        guard_adjoint<double>(inner, g);
        btsa_bar += g.leftCols(k);
        v_bar += g.col(k);
      }
    }
    // B^T S A = (B^T S) A, v = B^T s, B^T S
    blocks::right_mul_t(A, btsa_bar, y_at);
    bts_bar += y_at;
    if (rec.need_a) blocks::pattern_dot(A, bts, btsa_bar, 1.0, a_bar);
    bt_bar.noalias() += v_bar * snext.transpose();
    next_s_vec_bar.noalias() += B * v_bar;
    if (symmetric_next) {  // B^T-bar += bts_bar S^T = (S bts_bar^T)^T, one pass over S
      bts_bar_t = bts_bar.transpose();
      Map s_times(p_times.data(), k, m);
      blocks::symmetric_times(Snext, bts_bar_t, s_times);
      bt_bar += s_times.transpose();
    } else {
      bt_bar.noalias() += bts_bar * Snext.transpose();
    }
    // S-bar_{t+1} = A P A^T + B bts_bar, one pass over its columns
    if (rec.need_s_mat[s]) {
      blocks::right_mul_any(A, true, w, nbar, B.data(), k, bts_bar.data(), m);
    } else {
      nbar.setZero();
      nbar.noalias() += B * bts_bar;
    }
    std::swap(s_mat_bar, next_s_mat_bar);
    s_vec_bar = next_s_vec_bar;
  }
  if (rec.need_q) q_bar += Map(s_mat_bar, k, k);
  if (rec.need_qg) qg_bar += s_vec_bar;
  b_bar += bt_bar.transpose();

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

template class BlockRiccatiSolver<float>;
template class BlockRiccatiSolver<double>;

}  // namespace koop::koopman
