// The Riccati recursion against independent solutions: the T-step LQR solved as one least-squares problem
// over the stacked controls, and the discrete algebraic Riccati equation solved by the doubling algorithm.

#include <doctest/doctest.h>

#include <Eigen/Cholesky>
#include <Eigen/LU>

#include "approx.hpp"
#include "koop/koopman/koopman_lqr.hpp"

using namespace koop;
using namespace koop::koopman;
using Md = Matrix<double>;

namespace {

struct Lqr {
  Md a, b, q, r, g;  // g is k x 1
};

Lqr random_lqr(Rng& rng, Index k, Index m, bool with_goal) {
  Lqr p;
  p.a = rng.normal_matrix<double>(k, k, 0.5);
  p.b = rng.normal_matrix<double>(k, m);
  p.q = rng.uniform_matrix<double>(k, 1, 0.5, 2.0).asDiagonal();
  p.r = rng.uniform_matrix<double>(m, 1, 0.5, 2.0).asDiagonal();
  p.g = with_goal ? rng.normal_matrix<double>(k, 1) : Md::Zero(k, 1);
  return p;
}

/// The first control of the T-step problem min sum_{t<T} |x_t - g|_Q^2 + |u_t|_R^2 + |x_T - g|_Q^2, from the
/// normal equations of the stacked controls U = (u_0, ..., u_{T-1}).
Md brute_force_first_control(const Lqr& p, const Md& x0, int horizon) {
  const Index k = p.a.rows(), m = p.b.cols(), n_u = m * horizon;
  Md lhs = Md::Zero(n_u, n_u), rhs = Md::Zero(n_u, 1);
  Md f = Md::Identity(k, k);  // x_t = f x0 + g_t U
  Md gt = Md::Zero(k, n_u);
  for (int t = 1; t <= horizon; ++t) {
    gt = p.a * gt;
    gt.middleCols((t - 1) * m, m) = p.b;
    f = p.a * f;
    lhs += gt.transpose() * p.q * gt;
    rhs -= gt.transpose() * p.q * (f * x0 - p.g);
  }
  for (int t = 0; t < horizon; ++t) lhs.block(t * m, t * m, m, m) += p.r;
  Md u = lhs.ldlt().solve(rhs);
  return u.topRows(m);
}

/// The stabilising solution of P = A^T P A - A^T P B (R + B^T P B)^-1 B^T P A + Q by the structure-preserving
/// doubling algorithm.
Md dare_doubling(const Lqr& p) {
  const Index k = p.a.rows();
  Md a = p.a, g = p.b * p.r.inverse() * p.b.transpose(), h = p.q;
  for (int i = 0; i < 60; ++i) {
    Eigen::PartialPivLU<Md> w(Md::Identity(k, k) + g * h);
    Md a_next = a * w.solve(a);
    Md g_next = g + a * w.solve(g * a.transpose());
    Md h_next = h + a.transpose() * h * w.solve(a);
    const bool converged = (h_next - h).norm() <= 1e-14 * h_next.norm();
    a = a_next;
    g = g_next;
    h = h_next;
    if (converged) break;
  }
  return h;
}

RiccatiTerms<double> solve(Tape<double>& t, const Lqr& p, int horizon) {
  return riccati<double>(t.constant(p.a), t.constant(p.b), t.constant(p.q), t.constant(p.r),
                         t.constant(Md(p.q * p.g)), horizon);
}

/// One side of a fused-vs-composed comparison: values, parameter gradients and guard counters.
struct RiccatiSide {
  std::vector<Md> values, grads;
  GuardStats stats;
};

/// Runs the one-node solver (fused) or the composed recursion on A, B, Q, R, Qg, with the inputs whose bit is
/// set in `constant` as tape constants, and backpropagates <seeds, (K0, k0, S0, s0)> unless every input is constant;
/// with `gains_only`, <seeds, (K0, k0)> alone, as a policy reads them (S0 and s0 are then never used).
RiccatiSide run_riccati(bool fused, Param<double>* const (&params)[5], unsigned constant, int horizon,
                        const Md (&seeds)[4], bool gains_only = false) {
  for (Param<double>* x : params) x->zero_grad();
  Tape<double> t;
  RiccatiSolver<double> solver;
  Var<double> in[5];
  for (int i = 0; i < 5; ++i) in[i] = (constant >> i) & 1 ? t.constant(params[i]->value) : t.param(*params[i]);
  RiccatiTerms<double> out = fused ? solver(in[0], in[1], in[2], in[3], in[4], horizon)
                                   : riccati<double>(in[0], in[1], in[2], in[3], in[4], horizon);
  RiccatiSide side;
  Var<double> loss = add(sum(mul(out.K0(), t.constant(seeds[0]))), sum(mul(out.k0(), t.constant(seeds[1]))));
  if (!gains_only)
    loss = add(loss, add(sum(mul(out.S0(), t.constant(seeds[2]))), sum(mul(out.s0(), t.constant(seeds[3])))));
  side.values = {out.K0().value(), out.k0().value()};
  if (!gains_only) side.values.insert(side.values.end(), {out.S0().value(), out.s0().value()});
  if (constant != 31) t.backward(loss);
  for (Param<double>* x : params) side.grads.push_back(x->grad);
  side.stats = t.guard_stats();
  return side;
}

/// Values to 1e-12, gradients to 1e-9 (relative to their size) and identical guard counters.
void check_same(const RiccatiSide& composed, const RiccatiSide& fused) {
  for (std::size_t i = 0; i < composed.values.size(); ++i)
    CHECK_MAT_NEAR(composed.values[i], fused.values[i], 1e-12 * (1 + composed.values[i].cwiseAbs().maxCoeff()));
  for (std::size_t i = 0; i < composed.grads.size(); ++i)
    CHECK_MAT_NEAR(composed.grads[i], fused.grads[i], 1e-9 * (1 + composed.grads[i].cwiseAbs().maxCoeff()));
  CHECK(composed.stats.solves == fused.stats.solves);
  CHECK(composed.stats.regularized == fused.stats.regularized);
  CHECK(composed.stats.clipped == fused.stats.clipped);
  CHECK(composed.stats.non_finite == fused.stats.non_finite);
}

}  // namespace

TEST_CASE("with phi the identity, the policy is the first control of the brute-force T-step LQR") {
  Rng rng(1);
  for (bool with_goal : {false, true})
    for (int horizon : {1, 2, 5, 12}) {
      CAPTURE(with_goal);
      CAPTURE(horizon);
      Lqr p = random_lqr(rng, 4, 2, with_goal);
      Md x0 = rng.normal_matrix<double>(4, 1);
      Tape<double> t;
      RiccatiTerms<double> r = solve(t, p, horizon);
      Md u = -r.K0().value() * x0 + r.k0().value();
      CHECK_MAT_NEAR(u, brute_force_first_control(p, x0, horizon), 1e-9);
      CHECK_MAT_NEAR(r.S0().value(), Md(r.S0().value().transpose()), 0);
    }
}

TEST_CASE("the module with an identity observable gives the brute-force control for a batch of states") {
  Rng rng(2);
  KoopmanLqr<double>::Def def;
  def.state_dim = def.latent_dim = 3;
  def.action_dim = 2;
  def.horizon = 6;
  def.phi_hidden = {};
  def.decoder = false;
  KoopmanLqr<double> policy("k", def, rng);
  policy.phi.layers[0].weight.value.setIdentity();
  policy.phi.layers[0].bias.value.setZero();
  policy.goal.value << 0.5, -1.0, 0.25;
  Lqr p{policy.a.value, policy.b.value, Md(policy.log_q.value.array().exp().matrix().asDiagonal()),
        Md(policy.log_r.value.array().exp().matrix().asDiagonal()), Md(policy.goal.value.transpose())};
  Md xs = rng.normal_matrix<double>(4, 3);
  Tape<double> t;
  Md u = policy.policy(t, t.constant(xs)).value();
  for (Index i = 0; i < xs.rows(); ++i)
    CHECK_MAT_NEAR(Md(u.row(i).transpose()), brute_force_first_control(p, xs.row(i).transpose(), def.horizon), 1e-9);
}

TEST_CASE("as T grows, S0 converges to the solution of the discrete algebraic Riccati equation") {
  Rng rng(3);
  for (int trial = 0; trial < 3; ++trial) {
    Lqr p = random_lqr(rng, 5, 2, false);
    Md dare = dare_doubling(p);
    // The doubling solution satisfies the DARE itself.
    Md residual = p.a.transpose() * dare * p.a -
                  p.a.transpose() * dare * p.b * (p.r + p.b.transpose() * dare * p.b).inverse() * p.b.transpose() *
                      dare * p.a +
                  p.q - dare;
    REQUIRE(residual.norm() < 1e-8 * dare.norm());
    double previous = INFINITY;
    for (int horizon : {5, 20, 80, 300}) {
      Tape<double> t;
      const double err = (solve(t, p, horizon).S0().value() - dare).norm() / dare.norm();
      CHECK(err <= previous + 1e-12);
      previous = err;
    }
    CHECK(previous < 1e-9);
  }
}

TEST_CASE("where float overflows in the reference code, k 32 T 100 stays finite forward and backward") {
  // The paper's initialisation: A and B drawn N(0, 1), so A has a spectral radius of about sqrt(32).
  KoopmanLqr<float>::Def def;
  def.state_dim = 8;
  def.action_dim = 4;
  def.latent_dim = 32;
  def.horizon = 100;
  def.a_init_std = 1.0;
  def.b_init_std = 1.0;
  def.decoder = false;
  int finite = 0;
  for (std::uint64_t seed = 0; seed < 20; ++seed) {
    Rng rng(seed);
    KoopmanLqr<float> policy("k", def, rng);
    Tape<float> t;
    Var<float> x = t.constant(rng.normal_matrix<float>(16, 8));
    Var<float> loss = mean(square(policy.policy(t, x)));
    t.backward(loss);
    bool ok = std::isfinite(loss.item());
    for (Param<float>* p : policy.params()) ok = ok && p->grad.allFinite();
    finite += ok;
  }
  CHECK(finite == 20);
}

TEST_CASE("a NaN inside the recursion is counted and never reaches the parameter gradients") {
  Rng rng(4);
  KoopmanLqr<double>::Def def;
  def.state_dim = 3;
  def.action_dim = 1;
  def.decoder = false;
  KoopmanLqr<double> policy("k", def, rng);
  policy.a.value(0, 0) = std::nan("");
  Tape<double> t;
  Var<double> u = policy.policy(t, t.constant(Md::Ones(2, 3)));
  CHECK_FALSE(u.value().allFinite());
  CHECK(t.guard_stats().non_finite >= 1);
  t.backward(sum(u));
  for (Param<double>* p : policy.koopman_params()) CHECK(p->grad.allFinite());
}

TEST_CASE("an adjoint that overflows inside the recursion is zeroed and counted, leaving a partial gradient") {
  // Why trainers must watch guard_stats().non_finite: here the forward pass and every parameter gradient are
  // finite, yet the recursion's contribution was dropped. (PPO skips such a step.) A long horizon, a strongly
  // unstable A and a weak B; A is redrawn from a fixed stream until the case appears.
  KoopmanLqr<float>::Def def;
  def.state_dim = 3;
  def.action_dim = 1;
  def.horizon = 255;
  def.phi_hidden = {8};
  def.decoder = false;
  def.goal = GoalMode::Origin;
  Rng rng(1);
  KoopmanLqr<float> policy("k", def, rng);
  const Matrix<float> b0 = policy.b.value * 1e-3f;
  bool found = false;
  for (int attempt = 0; attempt < 400 && !found; ++attempt) {
    policy.a.value = rng.normal_matrix<float>(4, 4, 3.0);
    policy.b.value = b0;
    for (Param<float>* p : policy.params()) p->zero_grad();
    Tape<float> t;
    Var<float> loss = mean(square(policy.policy(t, t.constant(rng.normal_matrix<float>(8, 3)))));
    if (!std::isfinite(loss.item()) || t.guard_stats().non_finite != 0) continue;
    t.backward(loss);
    bool grads_finite = true;
    for (Param<float>* p : policy.params()) grads_finite = grads_finite && p->grad.allFinite();
    found = grads_finite && t.guard_stats().non_finite > 0;
  }
  CHECK(found);
}

TEST_CASE("the recursion rejects a zero horizon and mismatched matrices") {
  Tape<double> t;
  Var<double> a = t.constant(Md::Identity(3, 3)), b = t.constant(Md::Ones(3, 1)), r = t.constant(Md::Ones(1, 1));
  Var<double> qg = t.constant(Md::Zero(3, 1));
  CHECK_THROWS_WITH_AS(riccati<double>(a, b, a, r, qg, 0), doctest::Contains("horizon 0"), Error);
  CHECK_THROWS_WITH_AS(riccati<double>(a, b, a, t.constant(Md::Ones(2, 2)), qg, 3), doctest::Contains("do not fit"), Error);
  KoopmanLqr<double>::Def def;
  def.state_dim = 2;
  def.action_dim = 1;
  def.horizon = 0;
  Rng rng(5);
  CHECK_THROWS_WITH_AS(KoopmanLqr<double>("k", def, rng), doctest::Contains("horizon"), Error);
}

TEST_CASE("the one-node solver equals the recursion composed of tape ops: values, gradients, guard events") {
  Rng rng(6);
  for (int trial = 0; trial < 12; ++trial) {
    const Index k = 2 + trial % 4, m = 1 + trial % 3;
    const int horizon = 1 + 3 * (trial % 4);
    const bool guarded = trial % 3 == 2;  // B with a zero column and a tiny R: every solve is regularised
    CAPTURE(trial);
    Lqr p = random_lqr(rng, k, m, true);
    if (guarded) {
      p.b.col(0).setZero();
      p.r(0, 0) = 1e-14;
    }
    Param<double> a("a", p.a), b("b", p.b), q("q", p.q), r("r", p.r), qg("qg", Md(p.q * p.g));
    Param<double>* const params[5] = {&a, &b, &q, &r, &qg};
    const Md seed_k = rng.normal_matrix<double>(m, k), seed_kff = rng.normal_matrix<double>(m, 1);
    const Md seed_s = rng.normal_matrix<double>(k, k), seed_sv = rng.normal_matrix<double>(k, 1);
    const Md seeds[4] = {seed_k, seed_kff, seed_s, seed_sv};
    const RiccatiSide composed = run_riccati(false, params, 0, horizon, seeds);
    const RiccatiSide fused = run_riccati(true, params, 0, horizon, seeds);
    check_same(composed, fused);
    if (guarded) CHECK(fused.stats.regularized > 0);
  }
}

TEST_CASE("the one-node solver equals the composed recursion where its kernels change path, and for a full Q") {
  // Below, at and above one SIMD vector of rows, ragged edges, m within and beyond the sums S B keeps in
  // registers (4), k 16 with 2m = 12 columns (eight at a time, then four); a full non-symmetric Q (the recursion
  // reads Q as given).
  Rng rng(8);
  struct Size {
    Index k, m;
    bool full_q;
  };
  for (const Size& z : {Size{3, 2, true}, Size{7, 1, false}, Size{8, 2, true}, Size{9, 3, false}, Size{16, 2, true},
                        Size{16, 6, false}, Size{17, 5, false}, Size{33, 2, true}, Size{64, 6, false}}) {
    CAPTURE(z.k);
    CAPTURE(z.m);
    Lqr p = random_lqr(rng, z.k, z.m, true);
    if (z.full_q) p.q += rng.normal_matrix<double>(z.k, z.k, 0.1);
    Param<double> a("a", p.a), b("b", p.b), q("q", p.q), r("r", p.r), qg("qg", Md(p.q * p.g));
    Param<double>* const params[5] = {&a, &b, &q, &r, &qg};
    const Md seeds[4] = {rng.normal_matrix<double>(z.m, z.k), rng.normal_matrix<double>(z.m, 1),
                         rng.normal_matrix<double>(z.k, z.k), rng.normal_matrix<double>(z.k, 1)};
    check_same(run_riccati(false, params, 0, 4, seeds), run_riccati(true, params, 0, 4, seeds));
  }
}

TEST_CASE("the fixed-size steps (k 4 with m 1 and 2, k 8 with m 4) equal the composed recursion") {
  // The node runs these sizes on fixed-size matrices of their own (and two neighbours on the general path); per
  // size, variant 0 a diagonal Q, 1 a full non-symmetric Q, 2 every solve regularised, 3 some inputs constant.
  Rng rng(13);
  int trial = 0;
  for (const auto& [k, m] : {std::pair<Index, Index>{4, 1}, {4, 2}, {8, 4}, {4, 3}, {8, 1}})  // the last two: general
    for (int variant = 0; variant < 4; ++variant, ++trial) {
      CAPTURE(k);
      CAPTURE(m);
      CAPTURE(variant);
      Lqr p = random_lqr(rng, k, m, true);
      if (variant == 1) p.q += rng.normal_matrix<double>(k, k, 0.1);
      if (variant == 2) {
        p.b.col(0).setZero();
        p.r(0, 0) = m == 1 ? 0.0 : 1e-14;  // one control: M = 0, not definite; more: ill-conditioned
      }
      const unsigned constant = variant == 3 ? 1u + static_cast<unsigned>(trial % 30) : 0u;
      Param<double> a("a", p.a), b("b", p.b), q("q", p.q), r("r", p.r), qg("qg", Md(p.q * p.g));
      Param<double>* const params[5] = {&a, &b, &q, &r, &qg};
      const Md seeds[4] = {rng.normal_matrix<double>(m, k), rng.normal_matrix<double>(m, 1),
                           rng.normal_matrix<double>(k, k), rng.normal_matrix<double>(k, 1)};
      const int horizon = 1 + variant * 2;
      const RiccatiSide fused = run_riccati(true, params, constant, horizon, seeds);
      check_same(run_riccati(false, params, constant, horizon, seeds), fused);
      if (variant == 2) CHECK(fused.stats.regularized > 0);
    }
}

TEST_CASE("a Q off the diagonal in a single entry is not taken for a diagonal one") {
  // The node scales rows for a diagonal S_T = Q; one nonzero entry anywhere off the diagonal (at either end of the
  // runs between diagonal entries, inside a vector of them and in a ragged tail) must take the general products.
  Rng rng(12);
  for (Index k : {5, 9, 16}) {
    const Index m = 2;
    for (const auto& [row, col] : {std::pair<Index, Index>{1, 0}, {0, 1}, {k - 1, k - 2}, {k - 2, k - 1},
                                   {k - 1, 0}, {0, k - 1}, {k / 2 + 1, k / 2 - 1}}) {
      CAPTURE(k);
      CAPTURE(row);
      CAPTURE(col);
      Lqr p = random_lqr(rng, k, m, true);
      p.q(row, col) = 0.3;
      Param<double> a("a", p.a), b("b", p.b), q("q", p.q), r("r", p.r), qg("qg", Md(p.q * p.g));
      Param<double>* const params[5] = {&a, &b, &q, &r, &qg};
      const Md seeds[4] = {rng.normal_matrix<double>(m, k), rng.normal_matrix<double>(m, 1),
                           rng.normal_matrix<double>(k, k), rng.normal_matrix<double>(k, 1)};
      check_same(run_riccati(false, params, 0, 3, seeds), run_riccati(true, params, 0, 3, seeds));
    }
  }
}

TEST_CASE("the one-node solver equals the composed recursion when any subset of A, B, Q, R, Qg is constant") {
  // The node skips the adjoints of inputs that need none; every subset must give the same values, gradients of
  // the others and guard events as the composed ops.
  Rng rng(7);
  for (int subset = 0; subset < 32; ++subset) {
    const Index k = 2 + subset % 3, m = 1 + subset % 2;
    const int horizon = 1 + subset % 5;
    const bool guarded = subset % 4 == 3;
    CAPTURE(subset);
    Lqr p = random_lqr(rng, k, m, true);
    if (guarded) {
      p.b.col(0).setZero();
      p.r(0, 0) = 1e-14;
    }
    Param<double> a("a", p.a), b("b", p.b), q("q", p.q), r("r", p.r), qg("qg", Md(p.q * p.g));
    Param<double>* const params[5] = {&a, &b, &q, &r, &qg};
    const Md seed_k = rng.normal_matrix<double>(m, k), seed_s = rng.normal_matrix<double>(k, k);
    const Md seed_kff = rng.normal_matrix<double>(m, 1), seed_sv = rng.normal_matrix<double>(k, 1);
    const Md seeds[4] = {seed_k, seed_kff, seed_s, seed_sv};
    const RiccatiSide composed = run_riccati(false, params, static_cast<unsigned>(subset), horizon, seeds);
    const RiccatiSide fused = run_riccati(true, params, static_cast<unsigned>(subset), horizon, seeds);
    check_same(composed, fused);
    for (int i = 0; i < 5; ++i)
      if ((subset >> i) & 1) CHECK(fused.grads[static_cast<std::size_t>(i)].cwiseAbs().maxCoeff() == 0.0);
  }
}

TEST_CASE("lqr_control on a solver's node equals k0^T - z K0^T on its slices, in value and gradient") {
  // The solvers slice their node only on demand; the control law reads the gains from the node itself.
  Rng rng(21);
  for (const auto& [k, m] : {std::pair<Index, Index>{4, 1}, {5, 2}, {16, 3}}) {
    CAPTURE(k);
    CAPTURE(m);
    Lqr p = random_lqr(rng, k, m, true);
    Param<double> a("a", p.a), b("b", p.b), q("q", p.q), r("r", p.r), qg("qg", Md(p.q * p.g));
    Param<double> z("z", rng.normal_matrix<double>(7, k));
    Param<double>* const params[6] = {&a, &b, &q, &r, &qg, &z};
    const Md seed = rng.normal_matrix<double>(7, m);
    std::vector<Md> values, grads[2];
    for (int sliced = 0; sliced < 2; ++sliced) {
      for (Param<double>* x : params) x->zero_grad();
      Tape<double> t;
      RiccatiSolver<double> solver;
      RiccatiTerms<double> terms = solver(t.param(a), t.param(b), t.param(q), t.param(r), t.param(qg), 3);
      CHECK(terms.packed().valid());
      CHECK(terms.controls() == m);
      const std::size_t nodes = t.size();
      Var<double> u = sliced ? transpose(terms.k0()) - matmul(t.param(z), transpose(terms.K0()))
                             : lqr_control(t.param(z), terms);
      if (!sliced) CHECK(t.size() == nodes + 2);  // z and the one control node: no slices
      values.push_back(u.value());
      t.backward(sum(u * t.constant(seed)));
      for (Param<double>* x : params) grads[sliced].push_back(x->grad);
    }
    CHECK_MAT_NEAR(values[0], values[1], 1e-12);
    for (std::size_t i = 0; i < grads[0].size(); ++i)
      CHECK_MAT_NEAR(grads[0][i], grads[1][i], 1e-12 * (1 + grads[1][i].cwiseAbs().maxCoeff()));
  }
}

TEST_CASE("lqr_control on riccati()'s four terms composes k0^T - z K0^T") {
  Rng rng(24);
  Lqr p = random_lqr(rng, 4, 2, true);
  Tape<double> t;
  RiccatiTerms<double> terms = solve(t, p, 3);
  CHECK_FALSE(terms.is_packed());
  const Md z = rng.normal_matrix<double>(5, 4);
  Md expected = -z * terms.K0().value().transpose();
  expected.rowwise() += terms.k0().value().col(0).transpose();
  CHECK_MAT_NEAR(lqr_control(t.constant(z), terms).value(), expected, 1e-12);
}

TEST_CASE("a solver's terms slice each part once, on first use, and lqr_control checks the latent width") {
  Rng rng(22);
  Lqr p = random_lqr(rng, 3, 2, false);
  Tape<double> t;
  RiccatiSolver<double> solver;
  RiccatiTerms<double> terms = solver(t.constant(p.a), t.constant(p.b), t.constant(p.q), t.constant(p.r),
                                      t.constant(Md(p.q * p.g)), 2);
  const std::size_t nodes = t.size();
  Var<double> s_first = terms.S0();
  CHECK(t.size() == nodes + 1);
  CHECK(terms.S0().is(s_first));
  CHECK(t.size() == nodes + 1);
  CHECK(terms.S0().rows() == 3);
  CHECK(terms.K0().rows() == 2);
  CHECK(terms.K0().cols() == 3);
  CHECK_MAT_NEAR(terms.S0().value(), solve(t, p, 2).S0().value(), 1e-12);
  CHECK_THROWS_WITH_AS(lqr_control(t.constant(Md::Ones(4, 2)), terms), doctest::Contains("lqr_control"), Error);
  RiccatiTerms<double> unread = solver(t.constant(p.a), t.constant(p.b), t.constant(p.q), t.constant(p.r),
                                       t.constant(Md(p.q * p.g)), 2);
  t.reset();  // a part first read after the reset names the stale node
  CHECK_THROWS_WITH_AS(unread.s0(), doctest::Contains("stale"), Error);
}

TEST_CASE("with only the gains read, the node skips the adjoints of S0 and s0 and still equals the composed one") {
  // A policy reads K0 and k0 alone: the node's seeds of S0 and s0 are then exactly zero and step 0 leaves their
  // adjoints out, as the composed recursion never visits an unused output. Fixed-size and general paths, T 1 (step
  // 0 the only one), regularised solves, clipped adjoints and constant inputs.
  Rng rng(23);
  int trial = 0;
  for (const auto& [k, m] : {std::pair<Index, Index>{4, 1}, {8, 4}, {5, 3}, {16, 2}})
    for (int horizon : {1, 3})
      for (int variant = 0; variant < 3; ++variant, ++trial) {
        CAPTURE(k);
        CAPTURE(m);
        CAPTURE(horizon);
        CAPTURE(variant);
        Lqr p = random_lqr(rng, k, m, true);
        if (variant == 1) {
          p.b.col(0).setZero();
          p.r(0, 0) = m == 1 ? 0.0 : 1e-14;  // one control: M = 0, not definite; more: ill-conditioned
        }
        Param<double> a("a", p.a), b("b", p.b), q("q", p.q), r("r", p.r), qg("qg", Md(p.q * p.g));
        Param<double>* const params[5] = {&a, &b, &q, &r, &qg};
        const double scale = variant == 1 ? 1e8 : 1.0;  // large seeds: the adjoint guard clips
        const Md seeds[4] = {rng.normal_matrix<double>(m, k, scale), rng.normal_matrix<double>(m, 1, scale),
                             Md::Zero(k, k), Md::Zero(k, 1)};
        const unsigned constant = variant == 2 ? 1u + static_cast<unsigned>(trial % 30) : 0u;
        const RiccatiSide fused = run_riccati(true, params, constant, horizon, seeds, true);
        check_same(run_riccati(false, params, constant, horizon, seeds, true), fused);
        if (variant == 1) CHECK(fused.stats.regularized > 0);
        // S0 read with a zero seed and s0 with a nonzero one, and the other way round: each flag skipped alone
        for (int zero_part = 2; zero_part < 4; ++zero_part) {
          Md partial[4] = {seeds[0], seeds[1], rng.normal_matrix<double>(k, k), rng.normal_matrix<double>(k, 1)};
          partial[zero_part].setZero();
          check_same(run_riccati(false, params, constant, horizon, partial),
                     run_riccati(true, params, constant, horizon, partial));
        }
      }
}

TEST_CASE("S0 and s0 formed on first read equal those formed at once, bit for bit, and copies share them") {
  // The dense node's general path leaves step 0's update of S for the first read of S0 or s0 (anomaly mode, which
  // checks every value, forms them at once); both must give the same bits. Diagonal and full Q, T 1 (step 0 the
  // only step) and 3.
  Rng rng(25);
  for (const auto& [k, m] : {std::pair<Index, Index>{5, 2}, {16, 2}, {9, 3}})
    for (int horizon : {1, 3})
      for (bool full_q : {false, true}) {
        CAPTURE(k);
        CAPTURE(horizon);
        CAPTURE(full_q);
        Lqr p = random_lqr(rng, k, m, true);
        if (full_q) p.q += rng.normal_matrix<double>(k, k, 0.1);
        Md s_mat[2], s_vec[2];
        for (int eager = 0; eager < 2; ++eager) {
          Tape<double> t;
          t.set_anomaly(eager == 1);
          RiccatiSolver<double> solver;
          RiccatiTerms<double> terms = solver(t.constant(p.a), t.constant(p.b), t.constant(p.q), t.constant(p.r),
                                              t.constant(Md(p.q * p.g)), horizon);
          if (!eager) {
            CHECK(terms.packed().value().bottomRows(k).array().isNaN().all());  // not formed until read
            const RiccatiTerms<double> copy = terms;
            s_vec[eager] = copy.s0().value();  // the copy's read forms both for the original too
            CHECK(terms.packed().value().bottomRows(k).allFinite());
          } else {
            s_vec[eager] = terms.s0().value();
          }
          s_mat[eager] = terms.S0().value();
        }
        CHECK_MAT_NEAR(s_mat[0], s_mat[1], 0);
        CHECK_MAT_NEAR(s_vec[0], s_vec[1], 0);
      }
}

TEST_CASE("S0 first read after backward, on a float tape, and after a reset and a new call") {
  // Backward leaves the records a deferred S_0 is formed from alone; on a float tape the node still works in
  // double; a reset makes the old terms stale even when a new call's state lands where theirs was.
  Rng rng(26);
  const Lqr p = random_lqr(rng, 6, 2, true);
  Md eager;
  {
    Tape<double> t;
    t.set_anomaly(true);
    RiccatiSolver<double> solver;
    eager = solver(t.constant(p.a), t.constant(p.b), t.constant(p.q), t.constant(p.r), t.constant(Md(p.q * p.g)), 3)
                .S0()
                .value();
  }
  Param<double> a("a", p.a);
  Tape<double> t;
  RiccatiSolver<double> solver;
  RiccatiTerms<double> terms =
      solver(t.param(a), t.constant(p.b), t.constant(p.q), t.constant(p.r), t.constant(Md(p.q * p.g)), 3);
  t.backward(sum(terms.K0()));
  CHECK_MAT_NEAR(terms.S0().value(), eager, 0);

  using Mf = Matrix<float>;
  Tape<float> tf;
  RiccatiSolver<float> solver_f;
  RiccatiTerms<float> terms_f = solver_f(tf.constant(Mf(p.a.cast<float>())), tf.constant(Mf(p.b.cast<float>())),
                                         tf.constant(Mf(p.q.cast<float>())), tf.constant(Mf(p.r.cast<float>())),
                                         tf.constant(Mf((p.q * p.g).cast<float>())), 3);
  CHECK(terms_f.S0().value().allFinite());
  CHECK_MAT_NEAR(Md(terms_f.S0().value().cast<double>()), eager, 1e-3 * (1 + eager.cwiseAbs().maxCoeff()));

  t.reset();
  RiccatiTerms<double> fresh =
      solver(t.constant(p.a), t.constant(p.b), t.constant(p.q), t.constant(p.r), t.constant(Md(p.q * p.g)), 3);
  CHECK_THROWS_WITH_AS(terms.s0(), doctest::Contains("stale"), Error);
  CHECK_MAT_NEAR(fresh.S0().value(), eager, 0);
}
