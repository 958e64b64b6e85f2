#include <doctest/doctest.h>

#include <cmath>
#include <limits>

#include "approx.hpp"
#include "koop/core/rng.hpp"
#include "koop/nn/optim.hpp"
#include "koop/nn/params.hpp"

using namespace koop;
using namespace koop::nn;
using Md = Matrix<double>;

TEST_CASE("Adam's first two steps match the update written out by hand") {
  Param<double> p("p", Md{{1.0, -2.0}});
  Adam<double> adam({{"all", {&p}, 0.1, 0.0}});
  Md g1{{0.5, -1.0}}, g2{{0.2, 0.4}};
  p.grad = g1;
  adam.step();
  // After one step m/(1-b1) = g and v/(1-b2) = g^2: the update is lr * g / (|g| + eps).
  Md expected1 = Md{{1.0, -2.0}} - 0.1 * (g1.array() / (g1.array().abs() + 1e-8)).matrix();
  CHECK_MAT_NEAR(p.value, expected1, 1e-12);
  p.grad = g2;
  adam.step();
  Md m = 0.9 * (0.1 * g1) + 0.1 * g2;
  Md v = 0.999 * (0.001 * g1.array().square()).matrix() + 0.001 * g2.array().square().matrix();
  Md mhat = m / (1 - 0.81), vhat = v / (1 - 0.999 * 0.999);
  Md expected2 = expected1 - 0.1 * (mhat.array() / (vhat.array().sqrt() + 1e-8)).matrix();
  CHECK_MAT_NEAR(p.value, expected2, 1e-12);
  CHECK(adam.steps() == 2);
  CHECK(p.version == 2);
}

TEST_CASE("parameter groups keep their own learning rates, and the scale multiplies them all") {
  Param<double> a("a", Md::Zero(1, 1)), b("b", Md::Zero(1, 1));
  Sgd<double> sgd({{"nets", {&a}, 0.1, 0.0}, {"koopman", {&b}, 0.01, 0.0}});
  a.grad.setOnes();
  b.grad.setOnes();
  sgd.step();
  CHECK(a.value(0, 0) == doctest::Approx(-0.1));
  CHECK(b.value(0, 0) == doctest::Approx(-0.01));
  sgd.set_lr_scale(0.5);
  sgd.step();
  CHECK(a.value(0, 0) == doctest::Approx(-0.15));
  CHECK(b.value(0, 0) == doctest::Approx(-0.015));
  sgd.zero_grad();
  CHECK(a.grad.isZero());
}

TEST_CASE("AdamW decays the weights directly; Adam adds the decay to the gradient") {
  Param<double> w1("w", Md::Constant(1, 1, 2.0)), w2("w", Md::Constant(1, 1, 2.0));
  Adam<double> adamw({{"g", {&w1}, 0.1, 0.5}}, {0.9, 0.999, 1e-8, true});
  Adam<double> adam({{"g", {&w2}, 0.1, 0.5}});
  w1.grad.setZero();
  w2.grad.setZero();
  adamw.step();
  adam.step();
  CHECK(w1.value(0, 0) == doctest::Approx(2.0 * (1 - 0.05)));  // no gradient: pure decay
  CHECK(w2.value(0, 0) == doctest::Approx(2.0 - 0.1));         // gradient 0.5 * 2 = 1 -> a full Adam step
  CHECK(w1.grad.isZero());                                     // the gradient buffer is left alone
}

TEST_CASE("SGD with momentum accumulates velocity") {
  Param<double> p("p", Md::Zero(1, 1));
  Sgd<double> sgd({{"g", {&p}, 1.0, 0.0}}, {0.9});
  p.grad.setOnes();
  sgd.step();
  sgd.step();
  CHECK(p.value(0, 0) == doctest::Approx(-(1.0 + 1.9)));
}

TEST_CASE("Adam minimises a quadratic, in float and double") {
  Param<float> p("p", Matrix<float>::Constant(3, 1, 5.0f));
  Adam<float> adam({{"g", {&p}, 0.05, 0.0}});
  for (int i = 0; i < 500; ++i) {
    adam.zero_grad();
    p.grad = 2.0f * (p.value.array() - 1.0f).matrix();
    adam.step();
  }
  CHECK((p.value.array() - 1.0f).abs().maxCoeff() < 1e-2f);
}

TEST_CASE("the optimiser refuses a parameter listed twice") {
  Param<double> p("p", Md::Zero(1, 1));
  CHECK_THROWS_WITH_AS(Adam<double>({{"a", {&p}, 0.1}, {"b", {&p}, 0.1}}), doctest::Contains("'p' appears twice"),
                       Error);
}

TEST_CASE("a step over a parameter resized after the optimiser was made is refused, naming it, and changes nothing") {
  Param<double> a("a", Md::Ones(2, 2)), w("w", Md::Ones(2, 2));
  Adam<double> adam({&a, &w}, 0.1);
  Sgd<double> sgd({&a, &w}, 0.1);
  a.grad.setOnes();
  w.value = Md::Ones(3, 2);
  w.grad = Md::Ones(3, 2);
  CHECK_THROWS_WITH_AS(adam.step(),
                       "Adam: parameter 'w' is 3x2 (gradient 3x2) but was 2x2 when the optimiser was made; make a new "
                       "optimiser after resizing a parameter",
                       Error);
  CHECK_THROWS_WITH_AS(sgd.step(), doctest::Contains("SGD: parameter 'w' is 3x2"), Error);
  CHECK(a.value == Md::Ones(2, 2));
  CHECK(adam.steps() == 0);
}

TEST_CASE("Adam state round-trips through an archive and continues identically") {
  Param<double> p("p", Md{{1.0, 2.0}}), q("p", Md{{1.0, 2.0}});
  Adam<double> a({{"g", {&p}, 0.1}}, {}), b({{"g", {&q}, 0.1}});
  for (int i = 0; i < 3; ++i) {
    p.grad = Md{{0.3 * i, -0.2}};
    a.step();
  }
  Archive ar;
  save_params<double>(ar, {&p});
  a.save_state(ar);
  load_params<double>(ar, {&q});
  b.load_state(ar);
  CHECK(b.steps() == 3);
  p.grad = q.grad = Md{{0.7, 0.1}};
  a.step();
  b.step();
  CHECK(p.value == q.value);
}

TEST_CASE("global-norm clipping scales all gradients together and reports non-finite ones") {
  Param<double> a("a", Md::Zero(1, 2)), b("b", Md::Zero(1, 1));
  a.grad = Md{{3.0, 0.0}};
  b.grad = Md{{4.0}};
  GradNorm n = clip_grad_norm<double>({&a, &b}, 1.0);
  CHECK(n.norm == doctest::Approx(5.0));
  CHECK(n.clipped);
  CHECK(n.finite);
  CHECK(std::sqrt(a.grad.squaredNorm() + b.grad.squaredNorm()) == doctest::Approx(1.0).epsilon(1e-5));
  GradNorm small = clip_grad_norm<double>({&a, &b}, 10.0);
  CHECK_FALSE(small.clipped);
  b.grad(0, 0) = std::nan("");
  GradNorm bad = clip_grad_norm<double>({&a, &b}, 1.0);
  CHECK_FALSE(bad.finite);
  CHECK_FALSE(bad.clipped);
  CHECK(a.grad(0, 0) == doctest::Approx(0.6).epsilon(1e-5));  // untouched
}

TEST_CASE("the gradient norm of float parameters of any size is their norm in double") {
  // Sizes below, at and past the norm's partial sums (32), with ragged tails; values spanning 12 orders.
  Rng rng(5);
  for (Index n : {1, 31, 32, 33, 100, 1057}) {
    CAPTURE(n);
    Param<float> a("a", Matrix<float>::Zero(1, n)), b("b", Matrix<float>::Zero(n, 3));
    a.grad = rng.normal_matrix<float>(1, n);
    b.grad = rng.normal_matrix<float>(n, 3) * 1e6f;
    b.grad(0, 0) = 1e-6f;
    double expected = 0;
    for (const Param<float>* p : {&a, &b})
      for (Index i = 0; i < p->grad.size(); ++i) expected += double(p->grad.data()[i]) * double(p->grad.data()[i]);
    const GradNorm g = clip_grad_norm<float>({&a, &b}, 0.0);
    CHECK(g.norm == doctest::Approx(std::sqrt(expected)).epsilon(1e-12));
    CHECK_FALSE(g.clipped);
  }
}

TEST_CASE("a linear schedule goes from start to end and stays there") {
  LinearSchedule s{1.0, 0.0, 10};
  CHECK(s.at(0) == 1.0);
  CHECK(s.at(5) == doctest::Approx(0.5));
  CHECK(s.at(10) == 0.0);
  CHECK(s.at(50) == 0.0);
  CHECK(s.at(-3) == 1.0);
}

TEST_CASE("optimiser state with a step count or moment no run produces is refused, leaving the state as it was") {
  Param<double> p("p", Md{{1.0, 2.0}});
  Adam<double> a({{"g", {&p}, 0.1}});
  p.grad = Md{{0.3, -0.2}};
  a.step();
  Archive good;
  a.save_state(good);
  for (std::int64_t steps : {std::int64_t{-1}, std::numeric_limits<std::int64_t>::max()}) {
    Archive bad = good;
    bad.put_int("optim/steps", steps);
    CHECK_THROWS_WITH_AS(a.load_state(bad), doctest::Contains("'optim/steps'"), Error);
  }
  Archive negative = good;
  negative.put<double>("optim/v/p", Md{{-1.0, 1.0}});
  CHECK_THROWS_WITH_AS(a.load_state(negative), doctest::Contains("negative second moment"), Error);
  CHECK(a.steps() == 1);
}

TEST_CASE("optimisers read naturally: one group from a list and a rate, groups without trailing settings") {
  Param<double> p("p", Md{{1.0, -2.0}}), q("q", Md{{1.0, -2.0}});
  Adam<double> one({&p}, 0.1);
  Adam<double> grouped({{"all", {&q}, 0.1}});
  for (int i = 0; i < 3; ++i) {
    p.grad = Md{{0.5, -0.25}} * (i + 1);
    q.grad = p.grad;
    one.step();
    grouped.step();
  }
  CHECK(p.value == q.value);
  REQUIRE(one.groups().size() == 1);
  CHECK(one.groups()[0].name == "all");
  CHECK(one.groups()[0].lr == 0.1);
  CHECK(one.groups()[0].weight_decay == 0);

  Param<double> r("r", Md{{1.0}}), s("s", Md{{1.0}});
  Adam<double> loose({&r}, 0.1, {.eps = 1.0}), tight({&s}, 0.1);
  r.grad = s.grad = Md{{1e-3}};
  loose.step();
  tight.step();
  CHECK(std::abs(r.value(0, 0) - 1.0) < std::abs(s.value(0, 0) - 1.0));  // eps 1 damps the step

  Param<double> u("u", Md{{1.0}}), w("w", Md{{1.0}});
  Sgd<double> plain({&u}, 0.5), with_momentum({{"g", {&w}, 0.5}}, {.momentum = 0.9});
  u.grad = w.grad = Md{{1.0}};
  plain.step();
  with_momentum.step();
  with_momentum.step();
  CHECK(u.value(0, 0) == doctest::Approx(0.5));
  CHECK(w.value(0, 0) == doctest::Approx(1.0 - 0.5 - 0.5 * 1.9));
}
