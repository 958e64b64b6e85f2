// The policy with block-diagonal dynamics: the same policy as a dense one holding the assembled A, the cached act,
// the eigenvalue bound, checkpoints, the fit losses, and the options it refuses.

#include <doctest/doctest.h>

#include <cmath>
#include <vector>

#include <Eigen/Eigenvalues>

#include "approx.hpp"
#include "koop/koopman/block_diagonal.hpp"
#include "koop/koopman/koopman_lqr.hpp"
#include "koop/nn/archive.hpp"
#include "koop/nn/params.hpp"

using namespace koop;
using namespace koop::koopman;
using Md = Matrix<double>;
using K = KoopmanLqr<double>;

namespace {

K::Def block_def(Index k = 5, double bound = 0) {
  K::Def d;
  d.state_dim = 3;
  d.action_dim = 2;
  d.latent_dim = k;
  d.horizon = 6;
  d.phi_hidden = {8};
  d.decoder_hidden = {8};
  d.dynamics = Dynamics::BlockDiagonal;
  d.max_eigen_magnitude = bound;
  return d;
}

/// A dense policy with the structured one's networks, B, Q, R, goal, and A = its assembled block-diagonal A.
void copy_to_dense(K& structured, K& dense) {
  std::vector<Param<double>*> from = structured.network_params(), to = dense.network_params();
  REQUIRE(from.size() == to.size());
  for (std::size_t i = 0; i < from.size(); ++i) to[i]->value = from[i]->value;
  dense.set_a(structured.a_matrix());
  dense.b.value = structured.b.value;
  dense.log_q.value = structured.log_q.value;
  dense.log_r.value = structured.log_r.value;
  dense.goal.value = structured.goal.value;
}

}  // namespace

TEST_CASE("block-diagonal dynamics give the dense policy's output and gradients for the assembled A") {
  for (double bound : {0.0, 0.9}) {
    CAPTURE(bound);
    Rng rng(31);
    K structured("k", block_def(5, bound), rng);
    K::Def dd = block_def(5);
    dd.dynamics = Dynamics::Dense;
    K dense("k", dd, rng);
    structured.goal.value.setConstant(0.3);
    copy_to_dense(structured, dense);
    const Md xs = rng.normal_matrix<double>(4, 3), us = rng.normal_matrix<double>(4, 2),
             xn = rng.normal_matrix<double>(4, 3);
    Md u[2];
    std::vector<Md> grads[2];
    for (int i = 0; i < 2; ++i) {
      K& p = i == 0 ? dense : structured;
      for (Param<double>* x : p.params()) x->zero_grad();
      Tape<double> t;
      Transitions<double> batch{t.constant(xs), t.constant(us), t.constant(xn)};
      KoopmanForward<double> f = p.forward(t, batch.x);
      CHECK(f.a.rows() == 5);
      CHECK(f.a_blocks.valid() == (i == 1));
      u[i] = f.u.value();
      t.backward(mean(square(f.u)) + p.fit_loss(t, batch, &f) + mean(p.cost_to_go(f)));
      grads[i] = {p.b.grad, p.log_q.grad, p.goal.grad};
      for (Param<double>* x : p.network_params()) grads[i].push_back(x->grad);
    }
    CHECK_MAT_NEAR(u[0], u[1], 1e-12);
    for (std::size_t j = 0; j < grads[0].size(); ++j)
      CHECK_MAT_NEAR(grads[0][j], grads[1][j], 1e-10 * (1 + grads[0][j].cwiseAbs().maxCoeff()));
    CHECK(structured.a_radius.grad.cwiseAbs().maxCoeff() > 0);
    CHECK(structured.a_angle.grad.cwiseAbs().maxCoeff() > 0);
  }
}

TEST_CASE("block-diagonal parameters: names, groups, layout and the real eigenvalues") {
  Rng rng(32);
  K::Def d = block_def(7);
  d.real_eigenvalues = 3;
  K p("k", d, rng);
  CHECK(p.a_pairs() == 2);
  CHECK(p.a_radius.value.cols() == 5);
  CHECK(p.a_angle.value.cols() == 2);
  CHECK(p.a.value.size() == 0);
  std::vector<std::string> names;
  for (Param<double>* x : p.koopman_params()) names.push_back(x->name);
  CHECK(names == std::vector<std::string>{"k.A_radius", "k.A_angle", "k.B", "k.log_q", "k.log_r", "k.goal"});
  const Md a = p.a_matrix();
  for (Index i = 0; i < 7; ++i)
    for (Index j = 0; j < 7; ++j)
      if (!(i / 2 == j / 2 && i < 4) && i != j) CHECK(a(i, j) == 0.0);
  CHECK(a(0, 0) == a(1, 1));
  CHECK(a(0, 1) == -a(1, 0));
  // k = 1: one real eigenvalue and no angles.
  K one("one", block_def(1), rng);
  CHECK(one.a_pairs() == 0);
  Tape<double> t;
  CHECK(one.policy(t, t.constant(Md::Ones(2, 3))).value().allFinite());
}

TEST_CASE("the eigenvalue bound holds from the start and for any raw value") {
  Rng rng(33);
  K p("k", block_def(9, 0.8), rng);
  CHECK(p.diagnostics().spectral_radius_a < 0.8);
  p.a_radius.value.setConstant(40.0);  // tanh saturates: |rho| -> 0.8 from below
  p.a_radius.value(0, 1) = -40.0;
  const Md a = p.a_matrix();
  const double radius = Eigen::EigenSolver<Md>(a, false).eigenvalues().cwiseAbs().maxCoeff();
  CHECK(radius <= 0.8);
  CHECK(radius > 0.79);
  CHECK(std::abs(p.diagnostics().spectral_radius_a - radius) < 1e-12);
  // Unbounded, the default initialisation spreads the eigenvalues over the unit disc.
  K free("free", block_def(64), rng);
  const double r = free.diagnostics().spectral_radius_a;
  CHECK(r < 1.0);
  CHECK(r > 0.7);
}

TEST_CASE("set_a_eigenvalues writes the blocks; act and act_batch follow the tape") {
  Rng rng(34);
  K p("k", block_def(5, 0.95), rng);
  Md rho(1, 3), th(1, 2);
  rho << 0.9, -0.5, 0.3;
  th << 0.2, 1.1;
  p.set_a_eigenvalues(rho, th);
  const Md blocks = p.a_blocks_matrix();
  CHECK(std::abs(blocks(0, 0) - 0.9 * std::cos(0.2)) < 1e-12);
  CHECK(std::abs(blocks(1, 2) + 0.5 * std::sin(1.1)) < 1e-12);  // rho -0.5
  CHECK(std::abs(blocks(0, 4) - 0.3) < 1e-12);
  CHECK_THROWS_WITH_AS(p.set_a_eigenvalues(Md::Constant(1, 3, 0.95), th), doctest::Contains("below"), Error);
  CHECK_THROWS_WITH_AS(p.set_a_eigenvalues(rho, Md::Ones(1, 3)), doctest::Contains("vector of 2"), Error);
  CHECK_THROWS_WITH_AS(p.set_a(Md::Identity(5, 5)), doctest::Contains("set_a_eigenvalues"), Error);

  const Md xs = rng.normal_matrix<double>(6, 3);
  Tape<double> t;
  const Md tape_u = p.policy(t, t.constant(xs)).value();
  Md batch_u(6, 2);
  p.act_batch(xs, batch_u);
  CHECK_MAT_NEAR(batch_u, tape_u, 1e-12);
  std::vector<double> x(3), u(2);
  for (Index j = 0; j < 3; ++j) x[static_cast<std::size_t>(j)] = xs(2, j);
  p.act(x, u);
  CHECK(std::abs(u[1] - tape_u(2, 1)) < 1e-12);
  CHECK(p.cache_fresh());
  p.a_angle.value(0, 0) += 0.01;  // a direct write makes the cache stale
  CHECK_FALSE(p.cache_fresh());
}

TEST_CASE("a saved block-diagonal policy loads back and acts the same") {
  Rng rng(35);
  K p("k", block_def(6, 0.99), rng);
  nn::Archive archive;
  nn::save_params(archive, p.params());
  Rng other(36);
  K q("k", block_def(6, 0.99), other);
  nn::load_params(nn::Archive::from_bytes(archive.to_bytes(), "memory"), q.params());
  const Md xs = rng.normal_matrix<double>(3, 3);
  Md up(3, 2), uq(3, 2);
  p.act_batch(xs, up);
  q.act_batch(xs, uq);
  CHECK(up == uq);
  // A dense checkpoint does not load into block-diagonal dynamics.
  K::Def dd = block_def(6);
  dd.dynamics = Dynamics::Dense;
  K dense("k", dd, rng);
  nn::Archive dense_archive;
  nn::save_params(dense_archive, dense.params());
  CHECK_THROWS_AS(nn::load_params(dense_archive, q.params()), Error);
}

TEST_CASE("the fit losses use the block-diagonal A") {
  Rng rng(37);
  K p("k", block_def(5), rng);
  const Md xs = rng.normal_matrix<double>(4, 3), us = rng.normal_matrix<double>(4, 2),
           xn = rng.normal_matrix<double>(4, 3);
  Tape<double> t;
  Transitions<double> batch{t.constant(xs), t.constant(us), t.constant(xn)};
  const Md a = p.a_matrix();
  const Md z = p.encode(t, batch.x).value(), zn = p.encode(t, batch.x_next).value();
  const Md d = zn - z * a.transpose() - us * p.b.value.transpose();
  CHECK(std::abs(p.fit_loss(t, batch).item() - d.array().square().mean()) < 1e-12);
  const double norm = std::sqrt(a.squaredNorm() + 1e-12) + std::sqrt(p.b.value.squaredNorm() + 1e-12);
  CHECK(std::abs(p.matrix_norm_loss(t).item() - norm) < 1e-12);
  const Md z2 = z * a.transpose() + us * p.b.value.transpose();
  const Md d2 = p.encode(t, batch.x_next).value() - z2;
  const double multi = p.multi_step_fit_loss(t, {batch.x, batch.x_next}, {batch.u}).item();
  CHECK(std::abs(multi - d2.array().square().mean()) < 1e-12);
}

TEST_CASE("block-diagonal dynamics refuse least squares and layouts that do not fit") {
  Rng rng(38);
  K::Def ls = block_def(4);
  ls.least_squares = true;
  CHECK_THROWS_WITH_AS(K("k", ls, rng), doctest::Contains("least squares"), Error);
  K::Def odd = block_def(5);
  odd.real_eigenvalues = 2;
  CHECK_THROWS_WITH_AS(K("k", odd, rng), doctest::Contains("must be even"), Error);
  K::Def negative = block_def(4, -1);
  CHECK_THROWS_WITH_AS(K("k", negative, rng), doctest::Contains("max_eigen_magnitude"), Error);
  CHECK(dynamics_from_name("block-diagonal") == Dynamics::BlockDiagonal);
  CHECK(dynamics_name(Dynamics::Dense) == "dense");
  CHECK_THROWS_WITH_AS(dynamics_from_name("diagonal"), doctest::Contains("known: dense, block-diagonal"), Error);
  K::Def dd;
  dd.state_dim = 2;
  dd.action_dim = 1;
  K dense("k", dd, rng);
  CHECK_THROWS_WITH_AS(dense.a_blocks_matrix(), doctest::Contains("dense"), Error);
}
