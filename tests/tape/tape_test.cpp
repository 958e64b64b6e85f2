// The tape itself: recording, backward, accumulation, no-grad, stale handles, anomaly mode, printing, custom ops,
// the size warning.

#include <doctest/doctest.h>

#include <algorithm>
#include <iostream>
#include <sstream>
#include <string>

#include "approx.hpp"
#include "koop/tape/custom_op.hpp"
#include "koop/tape/gradcheck.hpp"
#include "koop/tape/ops.hpp"
#include "koop/core/rng.hpp"

using namespace koop;
using Md = Matrix<double>;

TEST_CASE("backward gives the gradient of a small expression") {
  Tape<double> t;
  Param<double> w("w", Md{{1.0, 2.0}, {3.0, 4.0}});
  Md x{{1.0, -1.0}};
  // loss = sum(tanh(x W)) ; dloss/dW = x^T (1 - tanh^2(x W))
  Var<double> y = sum(tanh(matmul(t.constant(x), t.param(w))));
  t.backward(y);
  Md xw = x * w.value;
  Md expected = x.transpose() * (1 - xw.array().tanh().square()).matrix();
  CHECK_MAT_NEAR(w.grad, expected, 1e-14);
  CHECK(y.item() == doctest::Approx(xw.array().tanh().sum()));
}

TEST_CASE("parameter gradients accumulate until zero_grad") {
  Tape<double> t;
  Param<double> w("w", Md::Constant(2, 2, 0.5));
  Var<double> y = sum(square(t.param(w)));
  t.backward(y);
  Md once = w.grad;
  CHECK_MAT_NEAR(once, Md::Constant(2, 2, 1.0), 1e-15);
  t.backward(y);
  CHECK_MAT_NEAR(w.grad, 2 * once, 1e-15);
  t.reset();
  t.backward(sum(square(t.param(w))));
  CHECK_MAT_NEAR(w.grad, 3 * once, 1e-15);
  w.zero_grad();
  CHECK(w.grad.isZero());
}

TEST_CASE("a parameter used twice on one tape gets both contributions") {
  Tape<double> t;
  Param<double> w("w", Md::Constant(1, 3, 2.0));
  Var<double> a = t.param(w), b = t.param(w);
  t.backward(sum(mul(a, b)));  // d/dw w^2 = 2w
  CHECK_MAT_NEAR(w.grad, Md::Constant(1, 3, 4.0), 1e-15);
}

TEST_CASE("leaves with requires_grad expose their adjoint; constants do not take one") {
  Tape<double> t;
  Var<double> x = t.leaf(Md{{1.0, 2.0, 3.0}}, true);
  Var<double> c = t.constant(Md{{2.0, 2.0, 2.0}});
  t.backward(sum(mul(x, c)));
  CHECK_MAT_NEAR(x.grad(), Md::Constant(1, 3, 2.0), 1e-15);
  CHECK_FALSE(c.requires_grad());
  CHECK_THROWS_AS(c.grad(), Error);
}

TEST_CASE("nodes that backward does not reach have a zero adjoint and cost nothing") {
  Tape<double> t;
  Var<double> x = t.leaf(Md::Ones(2, 2), true);
  Var<double> unused = exp(x);
  Var<double> y = sum(scale(x, 3.0));
  t.backward(y);
  CHECK(unused.grad().isZero());
  CHECK_MAT_NEAR(x.grad(), Md::Constant(2, 2, 3.0), 1e-15);
}

TEST_CASE("backward on a non-scalar output needs a seed of its shape") {
  Tape<double> t;
  Var<double> x = t.leaf(Md::Ones(2, 3), true);
  Var<double> y = scale(x, 2.0);
  CHECK_THROWS_WITH_AS(t.backward(y), doctest::Contains("2x3"), Error);
  CHECK_THROWS_AS(t.backward(y, Md::Ones(3, 2)), Error);
  t.backward(y, Md::Constant(2, 3, 0.5));
  CHECK_MAT_NEAR(x.grad(), Md::Ones(2, 3), 1e-15);
}

TEST_CASE("no-grad records no gradient and leaves parameters alone") {
  Tape<double> t;
  Param<double> w("w", Md::Ones(2, 2));
  Var<double> y;
  {
    NoGrad<double> guard(t);
    y = sum(exp(t.param(w)));
    CHECK_FALSE(t.grad_enabled());
  }
  CHECK(t.grad_enabled());
  CHECK_FALSE(y.requires_grad());
  CHECK(y.item() == doctest::Approx(4 * std::exp(1.0)));
  // A backward pass from it would change no gradient: refused, naming the output, rather than silently zero.
  CHECK_THROWS_WITH_AS(t.backward(y),
                       "backward: output #2 (sum) depends on no parameter or leaf that requires a gradient (recorded "
                       "under NoGrad, or from constants only), so no gradient would change",
                       Error);
  CHECK_THROWS_AS(t.backward(sum(t.constant(Md::Ones(2, 2)))), Error);
  CHECK(w.grad.isZero());
}

TEST_CASE("a handle used after reset raises a clear error") {
  Tape<double> t;
  Var<double> x = t.leaf(Md::Ones(2, 2), true);
  CHECK(x.valid());
  t.reset();
  CHECK_FALSE(x.valid());
  CHECK_THROWS_WITH_AS(x.value(), doctest::Contains("stale"), Error);
  CHECK_THROWS_WITH_AS(tanh(x), doctest::Contains("tanh: stale"), Error);
  Var<double> empty;
  CHECK_THROWS_AS(empty.rows(), Error);
  Tape<double> other;
  Var<double> foreign = other.leaf(Md::Ones(2, 2), false);
  Var<double> mine = t.leaf(Md::Ones(2, 2), false);
  CHECK_THROWS_WITH_AS(add(mine, foreign), doctest::Contains("another tape"), Error);
}

TEST_CASE("shape errors name the op and the shapes") {
  Tape<double> t;
  Var<double> a = t.constant(Md::Ones(3, 4)), b = t.constant(Md::Ones(5, 2));
  CHECK_THROWS_WITH_AS(matmul(a, b), doctest::Contains("matmul: shapes 3x4 and 5x2"), Error);
  CHECK_THROWS_WITH_AS(add(a, b), doctest::Contains("add: shapes 3x4 and 5x2 do not broadcast"), Error);
  CHECK_THROWS_WITH_AS(solve_spd(a, b), doctest::Contains("not square"), Error);
  CHECK_THROWS_WITH_AS(slice(a, 2, 0, 2, 1), doctest::Contains("outside the 3x4"), Error);
  CHECK_THROWS_WITH_AS(concat(std::vector<Var<double>>{a, b}, Dim::Rows), doctest::Contains("concat"), Error);
  CHECK_THROWS_AS(diag(a), Error);
  CHECK_THROWS_AS(clamp(a, 1.0, -1.0), Error);
}

TEST_CASE("anomaly mode names the first op that makes a NaN or Inf") {
  Tape<double> t;
  t.set_anomaly(true);
  Var<double> x = t.leaf(Md{{1.0, -1.0}}, true);
  Var<double> e = exp(x);
  CHECK_THROWS_WITH_AS(log(neg(e)), doctest::Contains("op 'log'"), AnomalyError);

  t.reset();
  // sqrt(0) is fine forward; its derivative 0.5 / 0 is infinite in backward.
  Var<double> z = t.leaf(Md{{0.0, 4.0}}, true);
  Var<double> y = sum(sqrt(z));
  CHECK_THROWS_WITH_AS(t.backward(y), doctest::Contains("backward of op 'sqrt'"), AnomalyError);

  t.set_anomaly(false);
  t.reset();
  Var<double> quiet = log(t.constant(Md{{-1.0}}));
  CHECK(std::isnan(quiet.item()));
}

TEST_CASE("the tape printer lists every node with its op, shape, inputs and parameter name") {
  Tape<double> t;
  Param<double> w("layer.w", Md::Ones(3, 2));
  Var<double> x = t.constant(Md::Ones(4, 3));
  Var<double> wv = t.param(w);
  sum(matmul(x, wv));
  const std::string text = t.to_string();
  CHECK(text.find("4 nodes") != std::string::npos);
  CHECK(text.find("matmul") != std::string::npos);
  CHECK(text.find("'layer.w'") != std::string::npos);
  CHECK(text.find("<- #0 #1") != std::string::npos);
}

TEST_CASE("a custom op takes part in backward and passes gradcheck") {
  Rng rng(5);
  Param<double> x("x", rng.normal_matrix<double>(3, 2));
  auto cube = [](Var<double> v) {
    Tape<double>& t = v.tape();
    return custom_op<double>(
        t, "cube", {v}, v.rows(), v.cols(), [](OpContext<double>& c) { c.out() = c.in(0).array().cube().matrix(); },
        [](OpContext<double>& c) {
          c.grad_in(0).array() += 3.0 * c.in(0).array().square() * c.grad_out().array();
        });
  };
  GradcheckResult r = gradcheck({&x}, [&](Tape<double>& t) { return cube(t.param(x)); });
  CHECK(r.pass);
  Tape<double> t;
  Var<double> y = cube(t.param(x));
  CHECK_MAT_NEAR(y.value(), x.value.array().cube().matrix(), 1e-15);
  CHECK(t.to_string().find("cube") != std::string::npos);
}

TEST_CASE("custom ops may capture state that needs destruction") {
  Tape<double> t;
  auto owned = std::make_shared<int>(7);
  std::weak_ptr<int> watch = owned;
  Var<double> x = t.leaf(Md::Ones(1, 1), true);
  custom_op<double>(
      t, "capture", {x}, 1, 1, [](OpContext<double>& c) { c.out() = c.in(0); },
      [held = std::move(owned)](OpContext<double>& c) { c.grad_in(0) += c.grad_out() * static_cast<double>(*held); });
  CHECK_FALSE(watch.expired());
  t.reset();
  CHECK(watch.expired());
}

TEST_CASE_TEMPLATE("float and double tapes compute the same thing", S, float, double) {
  Rng rng(11);
  Param<S> w("w", rng.normal_matrix<S>(3, 4));
  Matrix<S> x = rng.normal_matrix<S>(5, 3);
  Tape<S> t;
  t.backward(mean(square(tanh(matmul(t.constant(x), t.param(w))))));
  Md xd = x.template cast<double>(), wd = w.value.template cast<double>();
  Md h = (xd * wd).array().tanh();
  Md dh = 2.0 * h / static_cast<double>(h.size());
  Md expected = xd.transpose() * (dh.array() * (1 - h.array().square())).matrix();
  const double tol = std::is_same_v<S, float> ? 1e-5 : 1e-14;
  CHECK_MAT_NEAR(w.grad.template cast<double>(), expected, tol);
}

TEST_CASE("detach stops the gradient") {
  Tape<double> t;
  Var<double> x = t.leaf(Md{{1.5, -2.0}}, true);
  t.backward(sum(mul(detach(x), x)));  // d/dx (c x) with c = x held constant
  CHECK_MAT_NEAR(x.grad(), (Md{{1.5, -2.0}}), 1e-15);
}

TEST_CASE("operators read like the math") {
  Tape<double> t;
  Var<double> a = t.constant(Md{{1.0, 2.0}}), b = t.constant(Md{{3.0, 5.0}});
  CHECK_MAT_NEAR((a + b).value(), (Md{{4.0, 7.0}}), 0);
  CHECK_MAT_NEAR((a - b).value(), (Md{{-2.0, -3.0}}), 0);
  CHECK_MAT_NEAR((-a).value(), (Md{{-1.0, -2.0}}), 0);
  CHECK_MAT_NEAR((2.0 * a + 1.0).value(), (Md{{3.0, 5.0}}), 0);
  CHECK_MAT_NEAR((a * 2 - 1).value(), (Md{{1.0, 3.0}}), 0);
  CHECK_MAT_NEAR((b / 2).value(), (Md{{1.5, 2.5}}), 0);
}

TEST_CASE("a tape never reset warns once on stderr past its size limit; one reset each iteration never does") {
  std::ostringstream captured;
  std::streambuf* const old = std::cerr.rdbuf(captured.rdbuf());
  const Eigen::MatrixXd m = Eigen::MatrixXd::Ones(8, 8);
  Tape<double> kept, reset;
  kept.set_size_warning(std::size_t{1} << 20);
  reset.set_size_warning(std::size_t{1} << 20);
  for (int iteration = 0; iteration < 200; ++iteration) {
    for (Tape<double>* t : {&kept, &reset}) {
      Var<double> x = t->constant(m);
      for (int k = 0; k < 20; ++k) x = tanh(x);
      if (t == &reset) t->reset();
    }
  }
  std::cerr.rdbuf(old);
  CHECK(kept.size_warned());
  CHECK_FALSE(reset.size_warned());
  const std::string text = captured.str();
  CHECK(text.find("koop: warning: a tape holds") == 0);
  CHECK(text.find("call reset() after each backward") != std::string::npos);
  CHECK(std::count(text.begin(), text.end(), '\n') == 1);  // once, for the one tape
}
