// The block-diagonal Riccati node against the dense one-node solver on the same A, assembled on the tape from the
// compact blocks: values, gradients with respect to the blocks, B, Q, R and Qg (and, through rotation_blocks, the
// eigenvalue radii and angles), and guard events.

#include <doctest/doctest.h>

#include <cmath>

#include "approx.hpp"
#include "koop/core/rng.hpp"
#include "koop/koopman/block_diagonal.hpp"
#include "koop/koopman/riccati_blocks.hpp"

using namespace koop;
using namespace koop::koopman;
using Md = Matrix<double>;

namespace {

/// One side of a comparison: values, parameter gradients and guard counters.
struct Side {
  std::vector<Md> values, grads;
  GuardStats stats;
};

/// Compact blocks, B, Q, R, Qg for k latent dimensions, `pairs` 2x2 blocks, m controls.
struct Problem {
  Md blocks, b, q, r, qg;
  Index pairs;
};

Problem random_problem(Rng& rng, Index k, Index pairs, Index m) {
  Problem p;
  p.pairs = pairs;
  p.blocks = rng.normal_matrix<double>(2, k, 0.7);
  for (Index i = 2 * pairs; i < k; ++i) p.blocks(1, i) = 0;  // unused entries of 1x1 blocks
  p.b = rng.normal_matrix<double>(k, m);
  const Md l = rng.normal_matrix<double>(k, k, 0.3);
  p.q = l * l.transpose() + Md::Identity(k, k);  // a full symmetric Q
  p.r = rng.uniform_matrix<double>(m, 1, 0.5, 2.0).asDiagonal();
  p.qg = rng.normal_matrix<double>(k, 1);
  return p;
}

/// The block node (structured) or the dense node on block_diagonal(blocks) with the inputs whose bit is set in
/// `constant` as tape constants, backpropagating <seeds, (K0, k0, S0, s0)>.
Side run(bool structured, Param<double>* const (&params)[5], Index pairs, unsigned constant, int horizon,
         const Md (&seeds)[4]) {
  for (Param<double>* x : params) x->zero_grad();
  Tape<double> t;
  Var<double> in[5];
  for (int i = 0; i < 5; ++i) in[i] = (constant >> i) & 1 ? t.constant(params[i]->value) : t.param(*params[i]);
  BlockRiccatiSolver<double> block_solver;
  RiccatiSolver<double> dense_solver;
  RiccatiTerms<double> out =
      structured ? block_solver(in[0], pairs, in[1], in[2], in[3], in[4], horizon)
                 : dense_solver(block_diagonal(in[0], pairs), in[1], in[2], in[3], in[4], horizon);
  Side side;
  side.values = {out.K0().value(), out.k0().value(), out.S0().value(), out.s0().value()};
  Var<double> loss = (sum(out.K0() * t.constant(seeds[0])) + sum(out.k0() * t.constant(seeds[1]))) +
                     (sum(out.S0() * t.constant(seeds[2])) + sum(out.s0() * t.constant(seeds[3])));
  if (constant != 31) t.backward(loss);
  for (Param<double>* x : params) side.grads.push_back(x->grad);
  side.stats = t.guard_stats();
  return side;
}

void check_same(const Side& dense, const Side& block) {
  for (std::size_t i = 0; i < dense.values.size(); ++i)
    CHECK_MAT_NEAR(dense.values[i], block.values[i], 1e-11 * (1 + dense.values[i].cwiseAbs().maxCoeff()));
  for (std::size_t i = 0; i < dense.grads.size(); ++i)
    CHECK_MAT_NEAR(dense.grads[i], block.grads[i], 1e-9 * (1 + dense.grads[i].cwiseAbs().maxCoeff()));
  CHECK(dense.stats.solves == block.stats.solves);
  CHECK(dense.stats.regularized == block.stats.regularized);
  CHECK(dense.stats.clipped == block.stats.clipped);
  CHECK(dense.stats.non_finite == block.stats.non_finite);
  CHECK(dense.stats.max_lambda == block.stats.max_lambda);
}

Side compare(const Problem& p, unsigned constant, int horizon, Rng& rng, Side* dense_out = nullptr) {
  const Index k = p.b.rows(), m = p.b.cols();
  Param<double> a("blocks", p.blocks), b("b", p.b), q("q", p.q), r("r", p.r), qg("qg", p.qg);
  Param<double>* const params[5] = {&a, &b, &q, &r, &qg};
  const Md seeds[4] = {rng.normal_matrix<double>(m, k), rng.normal_matrix<double>(m, 1),
                       rng.normal_matrix<double>(k, k), rng.normal_matrix<double>(k, 1)};
  const Side dense = run(false, params, p.pairs, constant, horizon, seeds);
  const Side block = run(true, params, p.pairs, constant, horizon, seeds);
  check_same(dense, block);
  if (dense_out) *dense_out = dense;
  return block;
}

}  // namespace

TEST_CASE("the block node equals the dense node on the assembled A: values, gradients, guard events") {
  Rng rng(21);
  for (int trial = 0; trial < 16; ++trial) {
    const Index k = 2 + trial % 7, m = 1 + trial % 3, pairs = (trial % 4 == 3) ? 0 : k / 2 - (trial % 2);
    const int horizon = 1 + 4 * (trial % 4);
    const bool guarded = trial % 3 == 2;  // B with a zero column and a tiny R: every solve is regularised
    CAPTURE(trial);
    Problem p = random_problem(rng, k, std::max<Index>(pairs, 0), m);
    if (guarded) {
      p.b.col(0).setZero();
      p.r(0, 0) = 1e-14;
    }
    const Side block = compare(p, 0, horizon, rng);
    if (guarded) CHECK(block.stats.regularized > 0);
    if (k > 2 * p.pairs) CHECK(block.grads[0].row(1).tail(k - 2 * p.pairs).cwiseAbs().maxCoeff() == 0.0);  // unused
  }
}

TEST_CASE("the block node equals the dense node with a non-symmetric Q and with large k") {
  Rng rng(22);
  Problem p = random_problem(rng, 5, 2, 2);
  p.q(0, 3) += 0.4;  // the recursion reads Q as given
  compare(p, 0, 4, rng);
  compare(random_problem(rng, 40, 19, 3), 0, 6, rng);
}

TEST_CASE("the block node equals the dense node at the sizes where its kernels change path") {
  // Whole SIMD tiles and ragged edges (k % 8), all 2x2 blocks or a tail of 1x1 blocks, m odd and even (S B two
  // columns at a time) and beyond 4, above 128 rows; each with a full, a diagonal and an almost diagonal Q.
  Rng rng(24);
  struct Size {
    Index k, pairs, m;
  };
  for (const Size& z : {Size{16, 8, 2}, Size{17, 7, 1}, Size{24, 12, 4}, Size{33, 16, 5}, Size{64, 32, 2},
                        Size{65, 30, 6}, Size{131, 65, 2}}) {
    CAPTURE(z.k);
    CAPTURE(z.m);
    Problem p = random_problem(rng, z.k, z.pairs, z.m);
    compare(p, 0, 4, rng);
    // The policy's diagonal Q (only its diagonal added per step), and one entry off it (the full path again).
    p.q = Md(p.q.diagonal().asDiagonal());
    compare(p, 0, 4, rng);
    p.q(z.k - 1, z.k / 2) = 0.3;
    compare(p, 0, 4, rng);
  }
}

TEST_CASE("the block node equals the dense node when any subset of blocks, B, Q, R, Qg is constant") {
  Rng rng(23);
  for (int subset = 0; subset < 32; ++subset) {
    const Index k = 3 + subset % 3, m = 1 + subset % 2;
    const int horizon = 1 + subset % 5;
    CAPTURE(subset);
    Problem p = random_problem(rng, k, 1, m);
    if (subset % 4 == 3) {
      p.b.col(0).setZero();
      p.r(0, 0) = 1e-14;
    }
    const Side block = compare(p, static_cast<unsigned>(subset), horizon, rng);
    for (int i = 0; i < 5; ++i)
      if ((subset >> i) & 1) CHECK(block.grads[static_cast<std::size_t>(i)].cwiseAbs().maxCoeff() == 0.0);
  }
}

TEST_CASE("guard events agree with the dense node: clipped adjoints and a NaN in A") {
  Rng rng(24);
  SUBCASE("clipped") {
    Problem p = random_problem(rng, 6, 3, 2);
    Param<double> a("blocks", p.blocks), b("b", p.b), q("q", p.q), r("r", p.r), qg("qg", p.qg);
    Param<double>* const params[5] = {&a, &b, &q, &r, &qg};
    const Md seeds[4] = {Md::Constant(2, 6, 1e3), Md::Constant(2, 1, 1e3), Md::Zero(6, 6), Md::Zero(6, 1)};
    auto with_clip = [&](bool structured) {
      for (Param<double>* x : params) x->zero_grad();
      Tape<double> t;
      BlockRiccatiSolver<double> bs;
      RiccatiSolver<double> ds;
      bs.guard().clip_norm = ds.guard().clip_norm = 1.0;
      Var<double> in[5];
      for (int i = 0; i < 5; ++i) in[i] = t.param(*params[i]);
      RiccatiTerms<double> out = structured ? bs(in[0], 3, in[1], in[2], in[3], in[4], 5)
                                            : ds(block_diagonal(in[0], 3), in[1], in[2], in[3], in[4], 5);
      t.backward(sum(out.K0() * t.constant(seeds[0])) + sum(out.k0() * t.constant(seeds[1])));
      Side s;
      s.values = {out.K0().value()};
      for (Param<double>* x : params) s.grads.push_back(x->grad);
      s.stats = t.guard_stats();
      return s;
    };
    const Side dense = with_clip(false), block = with_clip(true);
    check_same(dense, block);
    CHECK(block.stats.clipped > 0);
  }
  SUBCASE("NaN") {
    Problem p = random_problem(rng, 6, 2, 1);
    p.blocks(1, 2) = std::nan("");
    Param<double> a("blocks", p.blocks), b("b", p.b), q("q", p.q), r("r", p.r), qg("qg", p.qg);
    Param<double>* const params[5] = {&a, &b, &q, &r, &qg};
    const Md seeds[4] = {Md::Ones(1, 6), Md::Ones(1, 1), Md::Zero(6, 6), Md::Zero(6, 1)};
    const Side dense = run(false, params, 2, 0, 4, seeds), block = run(true, params, 2, 0, 4, seeds);
    CHECK(block.stats.non_finite > 0);
    CHECK(dense.stats.non_finite == block.stats.non_finite);
    CHECK(dense.stats.solves == block.stats.solves);
    for (const Md& g : block.grads) CHECK(g.allFinite());
  }
}

TEST_CASE("gradients with respect to eigenvalue radii and angles agree through either node") {
  Rng rng(25);
  const Index k = 7, m = 2, pairs = 3;
  for (double bound : {0.0, 0.95}) {
    CAPTURE(bound);
    Param<double> raw("raw", rng.normal_matrix<double>(1, k - pairs, 0.8));
    Param<double> angle("angle", rng.uniform_matrix<double>(1, pairs, 0, 3));
    Param<double> b("b", rng.normal_matrix<double>(k, m));
    const Md q = Md::Identity(k, k), r = Md::Identity(m, m), qg = rng.normal_matrix<double>(k, 1);
    const Md seed = rng.normal_matrix<double>(m, k);
    std::vector<Md> grads[2];
    Md gains[2];
    for (int structured = 0; structured < 2; ++structured) {
      for (Param<double>* x : {&raw, &angle, &b}) x->zero_grad();
      Tape<double> t;
      Var<double> rho = bound > 0 ? bound * tanh(t.param(raw)) : t.param(raw);
      Var<double> blocks = rotation_blocks(rho, t.param(angle));
      BlockRiccatiSolver<double> bs;
      RiccatiSolver<double> ds;
      RiccatiTerms<double> out =
          structured ? bs(blocks, pairs, t.param(b), t.constant(q), t.constant(r), t.constant(qg), 8)
                     : ds(block_diagonal(blocks, pairs), t.param(b), t.constant(q), t.constant(r), t.constant(qg), 8);
      t.backward(sum(out.K0() * t.constant(seed)));
      gains[structured] = out.K0().value();
      grads[structured] = {raw.grad, angle.grad, b.grad};
    }
    CHECK_MAT_NEAR(gains[0], gains[1], 1e-12);
    for (std::size_t i = 0; i < 3; ++i)
      CHECK_MAT_NEAR(grads[0][i], grads[1][i], 1e-10 * (1 + grads[0][i].cwiseAbs().maxCoeff()));
    CHECK(grads[1][0].cwiseAbs().maxCoeff() > 0);
    CHECK(grads[1][1].cwiseAbs().maxCoeff() > 0);
  }
}

TEST_CASE("rotation_blocks and block_diagonal build the documented A") {
  Tape<double> t;
  Md rho(1, 3), th(1, 1);
  rho << 0.5, -0.25, 2.0;
  th << 0.3;
  Var<double> c = rotation_blocks(t.constant(rho), t.constant(th));
  Md a = block_diagonal(c, 1).value();
  Md expected = Md::Zero(4, 4);
  expected.block(0, 0, 2, 2) << 0.5 * std::cos(0.3), -0.5 * std::sin(0.3), 0.5 * std::sin(0.3), 0.5 * std::cos(0.3);
  expected(2, 2) = -0.25;
  expected(3, 3) = 2.0;
  CHECK_MAT_NEAR(a, expected, 1e-15);
  CHECK_MAT_NEAR(block_diagonal_matrix(Md(c.value()), 1), expected, 0);
  // A block rho R(th) has the eigenvalues rho e^{+-i th}: determinant rho^2.
  CHECK(std::abs(expected(0, 0) * expected(1, 1) - expected(0, 1) * expected(1, 0) - 0.25) < 1e-15);
}

TEST_CASE("the block node rejects bad layouts and shapes") {
  Tape<double> t;
  BlockRiccatiSolver<double> bs;
  Var<double> blocks = t.constant(Md::Ones(2, 4)), b = t.constant(Md::Ones(4, 1)), q = t.constant(Md::Identity(4, 4));
  Var<double> r = t.constant(Md::Ones(1, 1)), qg = t.constant(Md::Zero(4, 1));
  CHECK_THROWS_WITH_AS(bs(blocks, 3, b, q, r, qg, 2), doctest::Contains("2 pairs <= k"), Error);
  CHECK_THROWS_WITH_AS(bs(t.constant(Md::Ones(3, 4)), 1, b, q, r, qg, 2), doctest::Contains("2 x k"), Error);
  CHECK_THROWS_WITH_AS(bs(blocks, 2, b, q, r, qg, 0), doctest::Contains("horizon 0"), Error);
  CHECK_THROWS_WITH_AS(bs(blocks, 2, b, q, t.constant(Md::Ones(2, 2)), qg, 2), doctest::Contains("do not fit"), Error);
  CHECK_THROWS_WITH_AS(rotation_blocks(t.constant(Md::Ones(1, 1)), t.constant(Md::Ones(1, 2))),
                       doctest::Contains("no more angles"), Error);
}

TEST_CASE("the block node's S0 and s0 formed on first read equal those formed at once, bit for bit") {
  // As the dense node, the block node leaves step 0's update of S for the first read of S0 or s0; anomaly mode
  // forms them at once. Diagonal and full Q, T 1 and 4, k 7 with a 1 x 1 block and k 16 (rows chunk by chunk).
  Rng rng(31);
  for (const auto& [k, pairs] : {std::pair<Index, Index>{7, 3}, {16, 8}})
    for (int horizon : {1, 4})
      for (bool full_q : {false, true}) {
        CAPTURE(k);
        CAPTURE(horizon);
        CAPTURE(full_q);
        Problem p = random_problem(rng, k, pairs, 2);
        if (!full_q) p.q = Md(p.q.diagonal().asDiagonal());
        Md s_mat[3], s_vec[3];
        for (int variant = 0; variant < 3; ++variant) {  // deferred, eager, deferred and read after backward
          Param<double> blocks("blocks", p.blocks);
          Tape<double> t;
          t.set_anomaly(variant == 1);
          BlockRiccatiSolver<double> solver;
          RiccatiTerms<double> terms = solver(t.param(blocks), pairs, t.constant(p.b), t.constant(p.q),
                                              t.constant(p.r), t.constant(p.qg), horizon);
          CHECK(terms.packed().value().bottomRows(k).array().isNaN().all() == (variant != 1));
          if (variant == 2) t.backward(sum(terms.K0()));  // mirrors S_1 whole in place
          s_mat[variant] = terms.S0().value();
          s_vec[variant] = terms.s0().value();
        }
        for (int variant : {0, 2}) {
          CHECK_MAT_NEAR(s_mat[variant], s_mat[1], 0);
          CHECK_MAT_NEAR(s_vec[variant], s_vec[1], 0);
        }
      }
}
