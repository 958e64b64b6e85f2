#pragma once
// What RiccatiSolver's forward pass records for its adjoint (internal to riccati.cpp and riccati_fixed.hpp; the
// block node shares without_unseeded_outputs and the deferred S_0): the sizes, which inputs need gradients, and
// every intermediate of each step, in arrays carved from the caller's tape.

#include <algorithm>
#include <cstdint>
#include <limits>
#include <new>
#include <type_traits>

#include "koop/koopman/block_kernels.hpp"
#include "koop/koopman/riccati.hpp"
#include "koop/koopman/small_kernels.hpp"
#include "koop/tape/op_builder.hpp"

namespace koop::koopman::riccati_detail {

/// Bump-carves 64-byte-aligned double arrays out of one arena allocation of the caller's tape.
template <class S>
class DoubleCarver {
 public:
  DoubleCarver(const OpBuilder<S>& t, Index doubles) {
    static_assert(sizeof(double) % sizeof(S) == 0);
    next_ = static_cast<double*>(static_cast<void*>(t.scratch(doubles * Index(sizeof(double) / sizeof(S)))));
    end_ = next_ + doubles;
  }
  /// n doubles, 64-byte aligned; throws koop::Error past the reserved size (a miscounted reservation).
  double* take(Index n) {
    double* p = next_;
    next_ += round(n);
    if (next_ > end_) throw Error("riccati: internal scratch reservation too small");
    return p;
  }
  /// n rounded up to whole cache lines of doubles.
  static Index round(Index n) { return small::lines(n); }

 private:
  double* next_;
  double* end_;
};

using Map = MatMap<double>;
using CMap = ConstMatMap<double>;

/// What one call recorded: sizes, which inputs need gradients, and every intermediate the adjoint reads.
struct Recursion {
  Index k = 0, m = 0;
  int horizon = 0;
  bool need_a = false, need_b = false, need_q = false, need_r = false, need_qg = false;
  double *a = nullptr, *b = nullptr;
  double *s_mat = nullptr, *s_vec = nullptr;  // S_t and s_t for t = 0..T (k x k and k x 1 each); S_T = Q, s_T = Qg
  double *sa = nullptr, *bts = nullptr, *btsa = nullptr, *v = nullptr, *l = nullptr, *x = nullptr;  // per step
  std::uint8_t* need_s_mat = nullptr;  // per t = 0..T: whether S_t needs a gradient
  std::uint8_t* need_s_vec = nullptr;
  std::uint8_t* need_m = nullptr;  // per step: whether M = B^T S B + R needs a gradient
  std::uint8_t* need_y = nullptr;  // per step: whether Y = [B^T S A, B^T s] needs a gradient

  // Step t reads S_{t+1}, s_{t+1} and writes S_t, s_t; every array starts on a cache line.
  static Index round(Index n) { return DoubleCarver<double>::round(n); }
  CMap S(int t) const { return CMap(s_mat + t * small::history_stride(k), k, k); }
  CMap s(int t) const { return CMap(s_vec + t * round(k), k, 1); }
  CMap SA(int t) const { return CMap(sa + t * round(k * k), k, k); }
  CMap BtS(int t) const { return CMap(bts + t * round(m * k), m, k); }
  CMap BtSA(int t) const { return CMap(btsa + t * round(m * k), m, k); }
  CMap V(int t) const { return CMap(v + t * round(m), m, 1); }
  CMap L(int t) const { return CMap(l + t * round(m * m), m, m); }
  CMap X(int t) const { return CMap(x + t * round(m * (k + 1)), m, k + 1); }
};

/// A writable view of a recorded array, for the forward pass that fills it.
inline Map writable(CMap c) { return Map(const_cast<double*>(c.data()), c.rows(), c.cols()); }
/// A read-only view of a writable array.
inline CMap readonly(Map c) { return CMap(c.data(), c.rows(), c.cols()); }

/// Which nodes of riccati()'s graph would need gradients at step s, from those of step s + 1 (only the guard
/// counters depend on it): fills need_m, need_y at s and need_s_mat, need_s_vec at s (R: Recursion or the block
/// node's, whose graph is riccati()'s on the dense A).
template <class R>
void record_needs(R& rec, int s) {
  const bool ns = rec.need_s_mat[s + 1], nv = rec.need_s_vec[s + 1];
  const bool n_sa = ns || rec.need_a, n_bts = rec.need_b || ns, n_btsa = rec.need_b || n_sa, n_v = rec.need_b || nv;
  rec.need_m[s] = n_bts || rec.need_b || rec.need_r;
  rec.need_y[s] = n_btsa || n_v;
  const bool n_x = rec.need_m[s] || rec.need_y[s];
  rec.need_s_mat[s] = rec.need_q || rec.need_a || n_sa || n_btsa || n_x;
  rec.need_s_vec[s] = rec.need_a || nv || n_x || n_v || rec.need_qg;
}

/// Doubles of scratch that hold without_unseeded_outputs' flags for horizon T.
inline Index unseeded_flag_doubles(int T) { return (2 * (T + 1) + 7) / 8; }

/// The flags of a recursion (Recursion, or the block node's) for a backward pass whose seeds of S_0 and s_0 may be
/// exactly zero (a policy reads only the gains): step 0 then skips those adjoints, as the composed recursion never
/// visits an unused output (the same gradients for finite values; a zero seed times a non-finite intermediate is
/// no longer NaN). The returned copy reads its S and s flags from `flags` (2 (T + 1) bytes).
template <class R>
R without_unseeded_outputs(const R& rec, bool s_mat_seeded, bool s_vec_seeded, std::uint8_t* flags) {
  const int n = rec.horizon + 1;
  R out = rec;
  std::copy(rec.need_s_mat, rec.need_s_mat + n, flags);
  std::copy(rec.need_s_vec, rec.need_s_vec + n, flags + n);
  flags[0] = flags[0] && s_mat_seeded;
  flags[n] = flags[n] && s_vec_seeded;
  out.need_s_mat = flags;
  out.need_s_vec = flags + n;
  return out;
}

/// What a solver keeps to form S_0 and s_0 on their first read (R: Recursion or the block node's).
template <class R, class S>
struct CostToGoState {
  R rec;
  Var<S> y;  // the solver's node, whose S0 and s0 block is filled
  bool q_diagonal = false;
};

/// What step 0 held for its update of S and s, rebuilt from the records (exact transposes) for a deferred S_0:
/// Q's k diagonal entries (a diagonal Q; else null) or sym(Q), (B^T S A)^T (k x m) and [K k]^T ((k + 1) x m).
struct Step0Inputs {
  Map qsym, btsa_t, xt;
  double* q_entries;
};

/// step0_inputs for a recursion (R: Recursion or the block node's), from the caller's tape arena.
template <class R, class S>
Step0Inputs step0_inputs(const R& rec, bool q_diagonal, const OpBuilder<S>& t) {
  const Index k = rec.k, m = rec.m;
  using C = DoubleCarver<S>;
  C carve(t, C::round(k * k) + C::round(k * m) + C::round((k + 1) * m) + C::round(k));
  Step0Inputs in{Map(carve.take(k * k), k, k), Map(carve.take(k * m), k, m), Map(carve.take((k + 1) * m), k + 1, m),
                 nullptr};
  if (q_diagonal) {
    in.q_entries = carve.take(k);
    for (Index i = 0; i < k; ++i) in.q_entries[i] = rec.S(rec.horizon)(i, i);
  } else {
    blocks::symmetrize(rec.S(rec.horizon), in.qsym);
  }
  in.btsa_t = rec.BtSA(0).transpose();
  in.xt = rec.X(0).transpose();
  return in;
}

/// Writes S_0 and s_0 (formed whole) into the solver's node y = [K0 k0; S0 s0], or NaN there while `pending`.
template <class R, class S>
void write_cost_to_go(const R& rec, Var<S> y, bool pending = false) {
  MatMap<S> out = OpBuilder<S>(y).out(y);
  if (pending) {
    out.bottomRows(rec.k).setConstant(std::numeric_limits<S>::quiet_NaN());
    return;
  }
  out.block(rec.m, 0, rec.k, rec.k) = rec.S(0).template cast<S>();
  out.block(rec.m, rec.k, rec.k, 1) = rec.s(0).template cast<S>();
}

/// `form` with `state` as a DeferredCostToGo, both in the caller's tape arena (which frees them without
/// destructors).
template <class R, class S>
DeferredCostToGo* defer_cost_to_go(const OpBuilder<S>& t, const CostToGoState<R, S>& state, void (*form)(void*)) {
  static_assert(std::is_trivially_destructible_v<CostToGoState<R, S>>);
  auto place = [&](std::size_t bytes) { return t.scratch((Index(bytes) + Index(sizeof(S)) - 1) / Index(sizeof(S))); };
  auto* kept = new (place(sizeof state)) CostToGoState<R, S>(state);
  return new (place(sizeof(DeferredCostToGo))) DeferredCostToGo{form, kept, false};
}

}  // namespace koop::koopman::riccati_detail
