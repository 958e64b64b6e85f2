// NnDynamics: the value and Jacobian without a tape against central differences, and the tape's version of both
// against the tape-free one, for every activation with a second derivative and for the residual form.

#include <doctest/doctest.h>

#include "approx.hpp"
#include "koop/il/nn_dynamics.hpp"
#include "koop/tape/gradcheck.hpp"
#include "ilqr_fixtures.hpp"

using namespace koop;
using namespace koop::il;
using namespace koop::il::test;

namespace {

/// The Jacobian of the tape-free step by central differences.
Md numeric_jacobian(NnDynamics<double>& f, const Vd& x, const Vd& u) {
  const Index n = x.size(), m = u.size();
  Md j(n, n + m);
  Vd z(n + m), xp(n), xm(n);
  z << x, u;
  for (Index c = 0; c < n + m; ++c) {
    const double h = 1e-6 * std::max(1.0, std::abs(z[c]));
    Vd zp = z, zm = z;
    zp[c] += h;
    zm[c] -= h;
    f.step(zp.head(n), zp.tail(m), xp);
    f.step(zm.head(n), zm.tail(m), xm);
    j.col(c) = (xp - xm) / (2 * h);
  }
  return j;
}

}  // namespace

TEST_CASE("NnDynamics: the Jacobian matches central differences for each activation, plain and residual") {
  using nn::Activation;
  for (Activation act : {Activation::Tanh, Activation::Elu, Activation::Sigmoid, Activation::Softplus,
                         Activation::Relu}) {
    for (bool residual : {false, true}) {
      CAPTURE(nn::activation_name(act));
      CAPTURE(residual);
      nn::Mlp<double> net = tanh_net(3, 2, 16, 7, act);
      NnDynamics<double> f(net, 3, 2, residual);
      Rng rng(3);
      const Vd x = rng.normal_matrix<double>(3, 1), u = rng.normal_matrix<double>(2, 1);
      Vd next(3), next2(3);
      Md jac(3, 5);
      f.linearize(x, u, next, jac);
      f.step(x, u, next2);
      CHECK_MAT_NEAR(next, next2, 1e-14);
      CHECK_MAT_NEAR(jac, numeric_jacobian(f, x, u), 1e-7);

      // The tape's value and Jacobian at the same point (a batch of two rows, the point second).
      Tape<double> t;
      Md z(2, 5);
      z.row(0) = rng.normal_matrix<double>(1, 5);
      z.row(1) << x.transpose(), u.transpose();
      NnDynamics<double>::Taped taped = f.record(t, t.constant(z), true);
      REQUIRE(taped.jacobians.size() == 2);
      CHECK_MAT_NEAR(Md(taped.next.value().row(1).transpose()), next, 1e-12);
      CHECK_MAT_NEAR(Md(taped.jacobians[1].value().transpose()), jac, 1e-12);
    }
  }
}

TEST_CASE("NnDynamics: the tape's Jacobian is differentiable in the weights (gradcheck)") {
  nn::Mlp<double> net = tanh_net(3, 1, 8, 11);
  NnDynamics<double> f(net, 3, 1, true);
  nn::ParamList<double> params;
  net.collect(params);
  Rng rng(5);
  const Md z = rng.normal_matrix<double>(3, 4);
  const GradcheckResult r = gradcheck(params, [&](Tape<double>& t) {
    NnDynamics<double>::Taped taped = f.record(t, t.constant(z), true);
    return taped.jacobians[0] + taped.jacobians[2] + 0.5 * slice(taped.next, 1, 0, 1, 3);
  });
  INFO(r.worst);
  CHECK(r.pass);
}

TEST_CASE("NnDynamics: sizes are checked, naming the function") {
  nn::Mlp<double> net = tanh_net(3, 1, 8, 1);
  CHECK_THROWS_WITH_AS(NnDynamics<double>(net, 3, 2, false), doctest::Contains("NnDynamics: net must map"), Error);
  CHECK_THROWS_WITH_AS(NnDynamics<double>(net, 0, 1, false), doctest::Contains("state_dim"), Error);
  NnDynamics<double> f(net, 3, 1, false);
  Vd next(3);
  CHECK_THROWS_WITH_AS(f.step(Vd::Zero(2), Vd::Zero(1), next), doctest::Contains("x must have 3"), Error);
  Tape<double> t;
  CHECK_THROWS_WITH_AS(f.record(t, t.constant(Md::Zero(1, 3)), false), doctest::Contains("NnDynamics::record"), Error);
}
