#include "koopman/riccati.hpp"

#include <fmt/format.h>

#include "tape/custom_op.hpp"

namespace koop::koopman {

template <class S>
RiccatiTerms<S> riccati(Var<S> a, Var<S> b, Var<S> q, Var<S> r, Var<S> qg, int horizon) {
  const Index k = a.rows(), m = b.cols();
  if (horizon < 1) throw Error(fmt::format("riccati: horizon {} must be at least 1", horizon));
  if (a.cols() != k || b.rows() != k || q.rows() != k || q.cols() != k || r.rows() != m || r.cols() != m ||
      qg.rows() != k || qg.cols() != 1)
    throw Error(fmt::format("riccati: A {}x{}, B {}x{}, Q {}x{}, R {}x{}, Qg {}x{} do not fit together", a.rows(),
                            a.cols(), b.rows(), b.cols(), q.rows(), q.cols(), r.rows(), r.cols(), qg.rows(), qg.cols()));
  const Var<S> at = transpose(a), bt = transpose(b);
  Var<S> s_mat = q, s_vec = qg;
  RiccatiTerms<S> out;
  for (int t = horizon - 1; t >= 0; --t) {
    Var<S> sa = matmul(s_mat, a);
    Var<S> bts = matmul(bt, s_mat);
    Var<S> btsa = matmul(bt, sa);
    Var<S> bts_vec = matmul(bt, s_vec);
    Var<S> gains = solve_spd(add(matmul(bts, b), r), concat<S>({btsa, bts_vec}, Dim::Cols));
    Var<S> gain = slice(gains, 0, 0, m, k), feedforward = slice(gains, 0, k, m, 1);
    s_mat = symmetrize(add(q, sub(matmul(at, sa), matmul(transpose(btsa), gain))));
    s_vec = add(sub(matmul(at, s_vec), matmul(transpose(gain), bts_vec)), qg);
    out.K0 = gain;
    out.k0 = feedforward;
  }
  out.S0 = s_mat;
  out.s0 = s_vec;
  return out;
}

template <class S>
RiccatiTerms<S> RiccatiSolver<S>::operator()(Var<S> a, Var<S> b, Var<S> q, Var<S> r, Var<S> qg, int horizon) {
  Tape<S>& t = a.tape();
  const Index k = a.rows(), m = b.cols();
  const GuardStats before = inner_.guard_stats();
  // The inner tape lives as long as the caller's: reset it only when the caller's tape moved on.
  if (t.uid() != outer_uid_ || t.generation() != outer_generation_) {
    inner_.reset();
    outer_uid_ = t.uid();
    outer_generation_ = t.generation();
  }
  // Inner leaves hold the inputs in double; only those the caller differentiates take gradients.
  const Var<S> outer_in[5] = {a, b, q, r, qg};
  Var<double> inner_in[5];
  for (int i = 0; i < 5; ++i) {
    t.check(outer_in[i], "riccati");
    inner_in[i] = inner_.leaf(outer_in[i].rows(), outer_in[i].cols(), t.needs(outer_in[i]));
    inner_.out(inner_in[i]) = t.val(outer_in[i]).template cast<double>();
  }
  RiccatiTerms<double> d = riccati<double>(inner_in[0], inner_in[1], inner_in[2], inner_in[3], inner_in[4], horizon);
  // Pack [K0 k0; S0 s0] into one (m + k) x (k + 1) node.
  Var<double> packed = concat<double>({concat<double>({d.K0, d.k0}, Dim::Cols), concat<double>({d.S0, d.s0}, Dim::Cols)},
                                      Dim::Rows);
  GuardStats& st = t.guard_stats_mut();
  const GuardStats& now = inner_.guard_stats();
  st.solves += now.solves - before.solves;
  st.regularized += now.regularized - before.regularized;
  st.non_finite += now.non_finite - before.non_finite;
  st.max_lambda = std::max(st.max_lambda, now.max_lambda);
  if (now.regularized > before.regularized) st.last_lambda = now.last_lambda;

  Tape<double>* inner = &inner_;
  Var<S> y = t.make("riccati", m + k, k + 1, {a, b, q, r, qg});
  t.out(y) = inner_.val(packed).template cast<S>();
  t.rule(y, [inner, packed, inner_in, y](Tape<S>& t) {
    const GuardStats before = inner->guard_stats();
    MatMap<double> seed(inner->scratch(y.rows() * y.cols()), y.rows(), y.cols());
    seed = t.adj(y).template cast<double>();
    inner->backward(packed, seed);
    GuardStats& st = t.guard_stats_mut();
    st.clipped += inner->guard_stats().clipped - before.clipped;
    st.non_finite += inner->guard_stats().non_finite - before.non_finite;
    for (std::uint32_t i = 0; i < 5; ++i) {
      Var<S> x = t.input(y, i);
      if (!t.needs(x)) continue;
      ConstMatMap<double> g = inner_in[i].grad();
      if (!g.allFinite()) {  // never pass a non-finite adjoint on to the parameters
        ++st.non_finite;
        continue;
      }
      t.adj(x) += g.template cast<S>();
    }
  });
  return {slice(y, 0, 0, m, k), slice(y, 0, k, m, 1), slice(y, m, 0, k, k), slice(y, m, k, k, 1)};
}

template RiccatiTerms<float> riccati<float>(Var<float>, Var<float>, Var<float>, Var<float>, Var<float>, int);
template RiccatiTerms<double> riccati<double>(Var<double>, Var<double>, Var<double>, Var<double>, Var<double>, int);
template class RiccatiSolver<float>;
template class RiccatiSolver<double>;

}  // namespace koop::koopman
