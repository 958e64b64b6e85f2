// Forward values of every op against plain Eigen, in float and double. Gradients are checked by gradcheck.

#include <doctest/doctest.h>

#include <Eigen/Cholesky>
#include <Eigen/LU>

#include <numbers>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "approx.hpp"
#include "koop/tape/ops.hpp"
#include "koop/core/rng.hpp"

using namespace koop;

namespace {
template <class S>
double tol() {
  return std::is_same_v<S, float> ? 2e-5 : 1e-13;
}
}  // namespace

TEST_CASE_TEMPLATE("linear algebra ops match Eigen", S, float, double) {
  using M = Matrix<S>;
  Rng rng(1);
  Tape<S> t;
  M a = rng.normal_matrix<S>(4, 3), b = rng.normal_matrix<S>(3, 5), sq = rng.normal_matrix<S>(4, 4);
  M bias = rng.normal_matrix<S>(1, 5), v = rng.normal_matrix<S>(4, 1);
  Var<S> A = t.constant(a), B = t.constant(b), SQ = t.constant(sq);
  CHECK_MAT_NEAR(matmul(A, B).value(), a * b, tol<S>());
  M ab = a * b;
  ab.rowwise() += bias.row(0);
  CHECK_MAT_NEAR(affine(A, B, t.constant(bias)).value(), ab, tol<S>());
  CHECK_MAT_NEAR(transpose(A).value(), a.transpose(), 0);
  CHECK_MAT_NEAR(symmetrize(SQ).value(), M(S(0.5) * (sq + sq.transpose())), tol<S>());
  CHECK_MAT_NEAR(diag(t.constant(v)).value(), M(v.asDiagonal()), 0);
  CHECK_MAT_NEAR(diag(t.constant(M(v.transpose()))).value(), M(v.asDiagonal()), 0);
  CHECK_MAT_NEAR(diag_part(SQ).value(), M(sq.diagonal()), 0);
}

TEST_CASE_TEMPLATE("matmul and affine match Eigen on both sides of the coefficient-product switch", S, float,
                   double) {
  // Narrow products (a dimension of a few entries) take the coefficient-based product, forward and backward; the
  // others Eigen's GEMM. Values and both adjoints against plain Eigen, at shapes on each side of every rule.
  using M = Matrix<S>;
  Rng rng(2);
  struct Case {
    Index n, in, out;
  };
  for (const Case& c : {Case{64, 3, 16}, Case{64, 16, 16}, Case{64, 16, 1}, Case{128, 32, 4}, Case{64, 4, 32},
                        Case{64, 32, 3}, Case{1, 3, 16}, Case{1, 32, 4}, Case{2, 8, 8}, Case{300, 20, 3},
                        Case{5, 200, 2}, Case{20, 2, 16}, Case{8, 4, 32}, Case{64, 32, 1},
                        Case{256, 8, 8}, Case{2048, 8, 8}, Case{200, 6, 64}}) {
    CAPTURE(c.n);
    CAPTURE(c.in);
    CAPTURE(c.out);
    const M x = rng.normal_matrix<S>(c.n, c.in), w = rng.normal_matrix<S>(c.in, c.out);
    const M bias = rng.normal_matrix<S>(1, c.out), seed = rng.normal_matrix<S>(c.n, c.out);
    for (bool with_bias : {false, true}) {
      Param<S> px("x", x), pw("w", w), pb("b", bias);
      Tape<S> t;
      Var<S> y = with_bias ? affine(t.param(px), t.param(pw), t.param(pb)) : matmul(t.param(px), t.param(pw));
      M expected = x * w;
      if (with_bias) expected.rowwise() += bias.row(0);
      const S scale = static_cast<S>(1 + c.in);  // sums of `in` products
      CHECK_MAT_NEAR(y.value(), expected, tol<S>() * scale);
      t.backward(sum(y * t.constant(seed)));
      CHECK_MAT_NEAR(px.grad, M(seed * w.transpose()), tol<S>() * static_cast<S>(1 + c.out));
      CHECK_MAT_NEAR(pw.grad, M(x.transpose() * seed), tol<S>() * static_cast<S>(1 + c.n));
    }
  }
}

TEST_CASE_TEMPLATE("affine_tanh is tanh(affine(x, W, b)) bit for bit, in value and every gradient", S, float,
                   double) {
  // One node for a tanh layer (what Mlp records): the same products, bias, tanh and derivative as the two nodes.
  using M = Matrix<S>;
  Rng rng(3);
  for (const auto& [n, in, out] : {std::tuple<Index, Index, Index>{64, 3, 16}, {128, 32, 32}, {1, 8, 32}, {5, 200, 2},
                                   {64, 16, 1}}) {
    CAPTURE(n);
    CAPTURE(in);
    CAPTURE(out);
    const M x = rng.normal_matrix<S>(n, in), w = rng.normal_matrix<S>(in, out, S(0.3)),
            bias = rng.normal_matrix<S>(1, out), seed = rng.normal_matrix<S>(n, out);
    M values[2], grads[2][3];
    for (int fused = 0; fused < 2; ++fused) {
      Param<S> px("x", x), pw("w", w), pb("b", bias);
      Tape<S> t;
      Var<S> y = fused ? affine_tanh(t.param(px), t.param(pw), t.param(pb))
                       : tanh(affine(t.param(px), t.param(pw), t.param(pb)));
      t.backward(sum(y * t.constant(seed)));
      values[fused] = y.value();
      grads[fused][0] = px.grad;
      grads[fused][1] = pw.grad;
      grads[fused][2] = pb.grad;
    }
    CHECK_MAT_NEAR(values[1], values[0], 0);
    for (int i = 0; i < 3; ++i) CHECK_MAT_NEAR(grads[1][i], grads[0][i], 0);
  }
  Tape<S> t;
  CHECK_THROWS_WITH_AS(affine_tanh(t.constant(M::Ones(2, 3)), t.constant(M::Ones(4, 2)), t.constant(M::Ones(1, 2))),
                       doctest::Contains("affine_tanh: x 2x3, W 4x2"), Error);
}

TEST_CASE_TEMPLATE("binary ops broadcast rows, columns and scalars", S, float, double) {
  using M = Matrix<S>;
  Rng rng(2);
  Tape<S> t;
  M a = rng.normal_matrix<S>(5, 3), b = rng.uniform_matrix<S>(5, 3, 0.5, 2);
  M row = rng.uniform_matrix<S>(1, 3, 0.5, 2), col = rng.uniform_matrix<S>(5, 1, 0.5, 2);
  Var<S> A = t.constant(a), B = t.constant(b), R = t.constant(row), C = t.constant(col);
  CHECK_MAT_NEAR(add(A, B).value(), M(a + b), tol<S>());
  CHECK_MAT_NEAR(sub(A, B).value(), M(a - b), tol<S>());
  CHECK_MAT_NEAR(mul(A, B).value(), M(a.cwiseProduct(b)), tol<S>());
  CHECK_MAT_NEAR(div(A, B).value(), M(a.cwiseQuotient(b)), tol<S>());
  CHECK_MAT_NEAR(minimum(A, B).value(), M(a.cwiseMin(b)), 0);
  CHECK_MAT_NEAR(maximum(A, B).value(), M(a.cwiseMax(b)), 0);
  M a_plus_row = a.rowwise() + row.row(0);
  CHECK_MAT_NEAR(add(A, R).value(), a_plus_row, tol<S>());
  CHECK_MAT_NEAR(add(R, A).value(), a_plus_row, tol<S>());
  M a_times_col = a.array().colwise() * col.col(0).array();
  CHECK_MAT_NEAR(mul(A, C).value(), a_times_col, tol<S>());
  M a_div_row = a.array().rowwise() / row.row(0).array();
  CHECK_MAT_NEAR(div(A, R).value(), a_div_row, tol<S>());
  M outer = col * row;  // 5x1 * 1x3: an outer product only when asked for
  CHECK_MAT_NEAR(mul(broadcast_to(C, 5, 3), R).value(), outer, tol<S>());
  CHECK_MAT_NEAR(add(A, t.scalar(S(2))).value(), M(a.array() + S(2)), tol<S>());
}

TEST_CASE_TEMPLATE("unary ops match Eigen", S, float, double) {
  using M = Matrix<S>;
  Rng rng(3);
  Tape<S> t;
  M x = rng.normal_matrix<S>(4, 3) * S(3), p = rng.uniform_matrix<S>(4, 3, 0.1, 4);
  Var<S> X = t.constant(x), P = t.constant(p);
  auto ax = x.array();
  CHECK_MAT_NEAR(scale(X, S(-1.5)).value(), M(S(-1.5) * x), tol<S>());
  CHECK_MAT_NEAR(shift(X, S(0.25)).value(), M(ax + S(0.25)), tol<S>());
  CHECK_MAT_NEAR(neg(X).value(), M(-x), 0);
  CHECK_MAT_NEAR(exp(X).value(), M(ax.exp()), tol<S>() * 100);
  CHECK_MAT_NEAR(log(P).value(), M(p.array().log()), tol<S>());
  CHECK_MAT_NEAR(tanh(X).value(), M(ax.tanh()), tol<S>());
  CHECK_MAT_NEAR(relu(X).value(), M(ax.max(S(0))), 0);
  CHECK_MAT_NEAR(elu(X, S(0.5)).value(), M((ax > 0).select(ax, S(0.5) * (ax.exp() - 1))), tol<S>());
  CHECK_MAT_NEAR(sigmoid(X).value(), M(1 / (1 + (-ax).exp())), tol<S>());
  CHECK_MAT_NEAR(softplus(X).value(), M((1 + ax.exp()).log()), tol<S>() * 10);
  CHECK_MAT_NEAR(square(X).value(), M(ax.square()), tol<S>());
  CHECK_MAT_NEAR(sqrt(P).value(), M(p.array().sqrt()), tol<S>());
  CHECK_MAT_NEAR(abs(X).value(), M(ax.abs()), 0);
  CHECK_MAT_NEAR(pow(P, S(1.7)).value(), M(p.array().pow(S(1.7))), tol<S>() * 10);
  CHECK_MAT_NEAR(clamp(X, S(-1), S(2)).value(), M(ax.max(S(-1)).min(S(2))), 0);
  CHECK_MAT_NEAR(detach(X).value(), x, 0);
}

TEST_CASE_TEMPLATE("softplus does not overflow for large inputs", S, float, double) {
  Tape<S> t;
  Matrix<S> x{{S(-200), S(0), S(200)}};
  Matrix<S> y = softplus(t.constant(x)).value();
  CHECK(y.allFinite());
  CHECK(static_cast<double>(y(0, 2)) == doctest::Approx(200));
  CHECK(static_cast<double>(y(0, 1)) == doctest::Approx(std::log(2.0)));
}

TEST_CASE_TEMPLATE("reductions, concat and slice match Eigen", S, float, double) {
  using M = Matrix<S>;
  Rng rng(4);
  Tape<S> t;
  M x = rng.normal_matrix<S>(4, 3), y = rng.normal_matrix<S>(2, 3), z = rng.normal_matrix<S>(4, 2);
  Var<S> X = t.constant(x), Y = t.constant(y), Z = t.constant(z);
  CHECK(static_cast<double>(sum(X).item()) == doctest::Approx(static_cast<double>(x.sum())));
  CHECK(static_cast<double>(mean(X).item()) == doctest::Approx(static_cast<double>(x.mean())));
  CHECK_MAT_NEAR(sum(X, Dim::Rows).value(), M(x.colwise().sum()), tol<S>());
  CHECK_MAT_NEAR(sum(X, Dim::Cols).value(), M(x.rowwise().sum()), tol<S>());
  CHECK_MAT_NEAR(mean(X, Dim::Rows).value(), M(x.colwise().mean()), tol<S>());
  CHECK_MAT_NEAR(mean(X, Dim::Cols).value(), M(x.rowwise().mean()), tol<S>());
  M stacked(6, 3);
  stacked << x, y;
  CHECK_MAT_NEAR(concat({X, Y}, Dim::Rows).value(), stacked, 0);
  M side(4, 5);
  side << x, z;
  CHECK_MAT_NEAR(concat<S>({X, Z}, Dim::Cols).value(), side, 0);
  CHECK_MAT_NEAR(slice(X, 1, 1, 2, 2).value(), M(x.block(1, 1, 2, 2)), 0);
}

TEST_CASE_TEMPLATE("Gaussian log-prob, entropy and MSE match their formulas", S, float, double) {
  using M = Matrix<S>;
  Rng rng(5);
  Tape<S> t;
  M x = rng.normal_matrix<S>(6, 2), mu = rng.normal_matrix<S>(6, 2), ls = rng.uniform_matrix<S>(1, 2, -1, 1);
  Var<S> lp = gaussian_log_prob(t.constant(x), t.constant(mu), t.constant(ls));
  REQUIRE(lp.rows() == 6);
  const double log2pi = std::log(2 * std::numbers::pi);
  for (Index i = 0; i < 6; ++i) {
    double expected = 0;
    for (Index j = 0; j < 2; ++j) {
      double sd = std::exp(static_cast<double>(ls(0, j)));
      double z = (static_cast<double>(x(i, j)) - static_cast<double>(mu(i, j))) / sd;
      expected += -0.5 * z * z - std::log(sd) - 0.5 * log2pi;
    }
    CHECK(static_cast<double>(lp.value()(i, 0)) == doctest::Approx(expected).epsilon(1e-5));
  }
  Var<S> h = gaussian_entropy(t.constant(ls));
  double entropy = 0;
  for (Index j = 0; j < 2; ++j) entropy += static_cast<double>(ls(0, j)) + 0.5 * (1 + log2pi);
  CHECK(static_cast<double>(h.item()) == doctest::Approx(entropy).epsilon(1e-5));
  CHECK(static_cast<double>(mse(t.constant(x), t.constant(mu)).item()) ==
        doctest::Approx(static_cast<double>((x - mu).squaredNorm() / 12)).epsilon(1e-5));
}

TEST_CASE_TEMPLATE("mse takes one operand broadcast to the other and refuses an outer difference", S, float, double) {
  using M = Matrix<S>;
  Tape<S> t;
  const M u = M::Constant(4, 1, S(1)), target = M::Constant(1, 4, S(3)), row = M::Constant(1, 1, S(2));
  CHECK(static_cast<double>(mse(t.constant(u), t.constant(row)).item()) == doctest::Approx(1.0));
  CHECK(static_cast<double>(mse(t.constant(target.transpose().eval()), t.constant(u)).item()) == doctest::Approx(4.0));
  // A behaviour-cloning loss with the target transposed by mistake: refused, not a 4 x 4 mean.
  CHECK_THROWS_WITH_AS(mse(t.constant(u), t.constant(target)),
                       "mse: a is 4x1 and b 1x4: both would stretch to 4x4; give them one shape, or one a row or "
                       "column of the other (broadcast_to makes an outer one explicit)",
                       Error);
}

TEST_CASE_TEMPLATE("binary ops refuse an outer broadcast unless it is spelled out with broadcast_to", S, float, double) {
  using M = Matrix<S>;
  Tape<S> t;
  const Var<S> col = t.constant(M::Constant(4, 1, S(2))), row = t.constant(M::Constant(1, 3, S(5)));
  const Var<S> one = t.scalar(S(1));
  // A 1 x 1 stretches both ways but never makes an outer result: it is always allowed.
  CHECK(add(col, one).value().rows() == 4);
  for (const auto& [name, op] : std::vector<std::pair<std::string, Var<S> (*)(Var<S>, Var<S>)>>{
           {"add", add<S>}, {"sub", sub<S>}, {"mul", mul<S>}, {"div", div<S>}, {"minimum", minimum<S>},
           {"maximum", maximum<S>}}) {
    CAPTURE(name);
    CHECK_THROWS_WITH_AS(op(col, row),
                         (name + ": a is 4x1 and b 1x3: both would stretch to 4x3; give them one shape, or one a row "
                                 "or column of the other (broadcast_to makes an outer one explicit)")
                             .c_str(),
                         Error);
    CHECK(op(broadcast_to(col, 4, 3), row).value().rows() == 4);
  }
  CHECK_MAT_NEAR(broadcast_to(row, 2, 3).value(), M::Constant(2, 3, S(5)), 0);
  CHECK_THROWS_WITH_AS(broadcast_to(row, 2, 4),
                       "broadcast_to: a 1x3 input does not stretch to 2x4 (each dimension must match or be 1)", Error);
}

TEST_CASE_TEMPLATE("solves and inverses match Eigen on well-conditioned inputs", S, float, double) {
  using M = Matrix<S>;
  Rng rng(6);
  Tape<S> t;
  M a = rng.normal_matrix<S>(4, 4);
  M spd = a * a.transpose() + M::Identity(4, 4), y = rng.normal_matrix<S>(4, 2);
  M general = a + M::Identity(4, 4) * S(4);
  Var<S> SPD = t.constant(spd), Y = t.constant(y), G = t.constant(general);
  const double tl = tol<S>() * 100;
  CHECK_MAT_NEAR(solve_spd(SPD, Y).value(), M(spd.llt().solve(y)), tl);
  CHECK_MAT_NEAR(inverse_spd(SPD).value(), M(spd.inverse()), tl);
  CHECK(static_cast<double>(logdet_spd(SPD).item()) ==
        doctest::Approx(std::log(static_cast<double>(spd.determinant()))).epsilon(1e-5));
  CHECK_MAT_NEAR(solve(G, Y).value(), M(general.partialPivLu().solve(y)), tl);
  CHECK_MAT_NEAR(inverse(G).value(), M(general.inverse()), tl);
  CHECK(t.guard_stats().regularized == 0);
}
