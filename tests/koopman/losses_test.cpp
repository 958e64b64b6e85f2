// The auxiliary losses as the paper defines them (element-wise mean squared errors), the fit mask, the matrix
// norm at zero, and one guard configuration for the training tape and the cached act().

#include <doctest/doctest.h>

#include <tuple>
#include <vector>

#include "approx.hpp"
#include "koop/koopman/koopman_lqr.hpp"

using namespace koop;
using namespace koop::koopman;
using Md = Matrix<double>;

namespace {

KoopmanLqr<double>::Def small_def() {
  KoopmanLqr<double>::Def d;
  d.state_dim = 3;
  d.action_dim = 2;
  d.latent_dim = 4;
  d.horizon = 5;
  d.phi_hidden = {8};
  d.decoder_hidden = {8};
  return d;
}

}  // namespace

TEST_CASE("the fit and reconstruction losses are means over every element, not sums over columns") {
  Rng rng(1);
  KoopmanLqr<double> p("k", small_def(), rng);
  const Md x = rng.normal_matrix<double>(7, 3), u = rng.normal_matrix<double>(7, 2), x2 = rng.normal_matrix<double>(7, 3);
  Tape<double> t;
  const Md z = p.encode(t, t.constant(x)).value(), z2 = p.encode(t, t.constant(x2)).value();
  const Md fit_residual = z2 - z * p.a.value.transpose() - u * p.b.value.transpose();
  const double fit = p.fit_loss(t, {t.constant(x), t.constant(u), t.constant(x2)}).item();
  CHECK(fit == doctest::Approx(fit_residual.array().square().mean()).epsilon(1e-12));
  const Md recons_residual = p.decode(t, t.constant(z)).value() - x;
  const double recons = p.recons_loss(t, t.constant(x)).item();
  CHECK(recons == doctest::Approx(recons_residual.array().square().mean()).epsilon(1e-12));
}

TEST_CASE("masked rows leave the fit loss and its gradient") {
  Rng rng(2);
  KoopmanLqr<double> p("k", small_def(), rng);
  Md x = rng.normal_matrix<double>(6, 3), u = rng.normal_matrix<double>(6, 2), x2 = rng.normal_matrix<double>(6, 3);
  Md mask = Md::Ones(6, 1);
  mask(1, 0) = mask(4, 0) = 0;
  auto loss_and_grad = [&](const Md& xs, const Md& us, const Md& x2s, const Md* m) {
    for (Param<double>* q : p.params()) q->zero_grad();
    Tape<double> t;
    Transitions<double> batch{t.constant(xs), t.constant(us), t.constant(x2s)};
    Var<double> l = p.fit_loss(t, batch, nullptr, m ? t.constant(*m) : Var<double>{});
    t.backward(l);
    return std::pair<double, Md>(l.item(), p.a.grad);
  };
  const auto [masked, masked_grad] = loss_and_grad(x, u, x2, &mask);
  // The same loss from the four kept rows alone, whatever garbage the masked rows hold.
  Md kx(4, 3), ku(4, 2), kx2(4, 3);
  for (Index i = 0, r = 0; i < 6; ++i)
    if (mask(i, 0) == 1) {
      kx.row(r) = x.row(i);
      ku.row(r) = u.row(i);
      kx2.row(r++) = x2.row(i);
    }
  const auto [kept, kept_grad] = loss_and_grad(kx, ku, kx2, nullptr);
  x2.row(1).setConstant(1e6);
  const auto [garbage, garbage_grad] = loss_and_grad(x, u, x2, &mask);
  CHECK(masked == doctest::Approx(kept).epsilon(1e-12));
  CHECK(garbage == doctest::Approx(kept).epsilon(1e-12));
  CHECK_MAT_NEAR(masked_grad, kept_grad, 1e-12);
  CHECK_MAT_NEAR(garbage_grad, kept_grad, 1e-12);
  Tape<double> t;
  Transitions<double> batch{t.constant(x), t.constant(u), t.constant(x2)};
  CHECK_THROWS_WITH_AS(p.fit_loss(t, batch, nullptr, t.constant(Md::Ones(5, 1))), doctest::Contains("fit mask is 5x1"),
                       Error);
}

TEST_CASE("a forward pass given the transitions encodes x and x' together, and the losses come out the same") {
  Rng rng(4);
  KoopmanLqr<double> p("k", small_def(), rng);
  const Md x = rng.normal_matrix<double>(5, 3), u = rng.normal_matrix<double>(5, 2), x2 = rng.normal_matrix<double>(5, 3);
  // The policy output plus the fit loss, with phi(x') from its own pass or from the forward pass's stacked one.
  auto run = [&](bool stacked) {
    for (Param<double>* q : p.params()) q->zero_grad();
    Tape<double> t;
    Transitions<double> batch{t.constant(x), t.constant(u), t.constant(x2)};
    KoopmanForward<double> f = p.forward(t, batch.x, stacked ? &batch : nullptr);
    CHECK(f.phi_next.valid() == stacked);
    Var<double> fit = p.fit_loss(t, batch, &f);
    t.backward(sum(f.u) + fit);
    std::vector<Md> grads;
    for (Param<double>* q : p.params()) grads.push_back(q->grad);
    return std::tuple<Md, double, std::vector<Md>>(f.u.value(), fit.item(), grads);
  };
  const auto [u_alone, fit_alone, grads_alone] = run(false);
  const auto [u_stacked, fit_stacked, grads_stacked] = run(true);
  CHECK_MAT_NEAR(u_stacked, u_alone, 1e-12);
  CHECK(fit_stacked == doctest::Approx(fit_alone).epsilon(1e-12));
  for (std::size_t i = 0; i < grads_alone.size(); ++i) CHECK_MAT_NEAR(grads_stacked[i], grads_alone[i], 1e-12);
  // Transitions from other states than the forward pass's are encoded on their own.
  Tape<double> t;
  Transitions<double> other{t.constant(x2), t.constant(u), t.constant(x)};
  CHECK_FALSE(p.forward(t, t.constant(x), &other).phi_next.valid());
}

TEST_CASE("the matrix-norm loss has a finite gradient at A = 0 and B = 0") {
  Rng rng(3);
  KoopmanLqr<double> p("k", small_def(), rng);
  p.a.value.setZero();
  p.b.value.setZero();
  Tape<double> t;
  Var<double> l = p.matrix_norm_loss(t);
  t.backward(l);
  CHECK(l.item() == doctest::Approx(2e-6));
  CHECK(p.a.grad.allFinite());
  CHECK(p.b.grad.allFinite());
  CHECK(p.a.grad.cwiseAbs().maxCoeff() == 0.0);
}

TEST_CASE("a non-default guard acts alike on the tape and in act(), and changing it refreshes the cache") {
  Rng rng(4);
  KoopmanLqr<double>::Def d = small_def();
  d.guard.max_condition = 2.0;  // regularises nearly every solve of this policy
  KoopmanLqr<double> p("k", d, rng);
  p.log_r.value.setConstant(-12.0);  // an ill-conditioned R, so the guard changes the gains
  const Md xs = rng.normal_matrix<double>(5, 3);
  auto act_rows = [&] {
    Md out(5, 2);
    std::vector<double> x(3), u(2);
    for (Index i = 0; i < 5; ++i) {
      for (Index j = 0; j < 3; ++j) x[static_cast<std::size_t>(j)] = xs(i, j);
      p.act(x, u);
      out.row(i) << u[0], u[1];
    }
    return out;
  };
  Tape<double> t;
  const Md guarded_tape = p.policy(t, t.constant(xs)).value();
  CHECK(t.guard_stats().regularized > 0);
  CHECK_MAT_NEAR(act_rows(), guarded_tape, 1e-12);

  p.guard() = GuardConfig{};
  CHECK_FALSE(p.cache_fresh());
  Tape<double> t2;
  const Md default_tape = p.policy(t2, t2.constant(xs)).value();
  CHECK((default_tape - guarded_tape).norm() > 1e-6);
  CHECK_MAT_NEAR(act_rows(), default_tape, 1e-12);
}
