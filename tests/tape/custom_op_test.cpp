// custom_op's checked views: every wrong size or index a forward or backward lambda can write or read throws
// koop::Error naming the op, in this Release build (NDEBUG) too, where Eigen's own assertions are compiled out.

#include <doctest/doctest.h>

#include "approx.hpp"
#include "koop/tape/custom_op.hpp"
#include "koop/tape/gradcheck.hpp"
#include "koop/tape/ops.hpp"
#include "koop/core/rng.hpp"

using namespace koop;
using Md = Matrix<double>;
using Ctx = OpContext<double>;

namespace {

/// A custom op on x with a declared rows x cols output, the given forward and a backward that does nothing.
template <class Forward>
Var<double> op_with_forward(Var<double> x, Index rows, Index cols, Forward forward) {
  return custom_op(x.tape(), "misused", {x}, rows, cols, forward, [](Ctx&) {});
}

/// A custom op on x that copies x forward and runs `backward`.
template <class Backward>
Var<double> op_with_backward(Var<double> x, Backward backward) {
  return custom_op(x.tape(), "misused", {x}, x.rows(), x.cols(), [](Ctx& c) { c.out() = c.in(0); }, backward);
}

}  // namespace

TEST_CASE("a forward that writes a result of the wrong shape throws, naming the op and both shapes") {
  Tape<double> t;
  Var<double> x = t.leaf(Md::Ones(2, 3), true);
  CHECK_THROWS_WITH_AS(op_with_forward(x, 3, 2, [](Ctx& c) { c.out() = c.in(0); }),
                       doctest::Contains("misused: a 2x3 result assigned to the 3x2 output"), Error);
  CHECK_THROWS_WITH_AS(op_with_forward(x, 2, 2, [](Ctx& c) { c.out().array() = c.in(0).array().square(); }),
                       doctest::Contains("misused: a 2x3 result assigned to the 2x2 output"), Error);
  CHECK_THROWS_WITH_AS(op_with_forward(x, 1, 1, [](Ctx& c) { c.out() += c.in(0); }),
                       doctest::Contains("a 2x3 result added to the 1x1 output"), Error);
  CHECK_THROWS_WITH_AS(op_with_forward(x, 1, 1, [](Ctx& c) { c.out() -= c.in(0); }),
                       doctest::Contains("a 2x3 result subtracted from the 1x1 output"), Error);
  // Products without a temporary are checked too: x x^T is 2x2, x^T x is 3x3.
  CHECK_NOTHROW(op_with_forward(x, 3, 3, [](Ctx& c) { c.out().noalias() = c.in(0).transpose() * c.in(0); }));
  CHECK_THROWS_WITH_AS(op_with_forward(x, 3, 3, [](Ctx& c) { c.out().noalias() = c.in(0) * c.in(0).transpose(); }),
                       doctest::Contains("a 2x2 result assigned to the 3x3 output"), Error);
  CHECK_THROWS_AS(op_with_forward(x, 3, 3, [](Ctx& c) { c.out().noalias() += c.in(0) * c.in(0).transpose(); }), Error);
}

TEST_CASE("element, row, column and block writes outside the output throw") {
  Tape<double> t;
  Var<double> x = t.leaf(Md::Ones(2, 3), true);
  CHECK_THROWS_WITH_AS(op_with_forward(x, 2, 3, [](Ctx& c) { c.out()(2, 0) = 1; }),
                       doctest::Contains("misused: element (2, 0) is outside the 2x3 output"), Error);
  CHECK_THROWS_AS(op_with_forward(x, 2, 3, [](Ctx& c) { c.out()(0, -1) = 1; }), Error);
  CHECK_THROWS_AS(op_with_forward(x, 2, 3, [](Ctx& c) { c.out()(6) = 1; }), Error);
  CHECK_THROWS_WITH_AS(op_with_forward(x, 2, 3, [](Ctx& c) { c.out().col(3).setZero(); }),
                       doctest::Contains("the 2x1 block at (0, 3) is outside the 2x3 output"), Error);
  CHECK_THROWS_AS(op_with_forward(x, 2, 3, [](Ctx& c) { c.out().row(0) = Md::Ones(1, 2); }), Error);
  CHECK_THROWS_AS(op_with_forward(x, 2, 3, [](Ctx& c) { c.out().block(1, 1, 2, 2).setZero(); }), Error);
  CHECK_THROWS_AS(op_with_forward(x, 2, 3, [](Ctx& c) { c.out().block(0, 0, 2, 2)(0, 2) = 1; }), Error);
}

TEST_CASE("reads outside an input, and inputs that do not exist, throw") {
  Tape<double> t;
  Var<double> x = t.leaf(Md::Ones(2, 3), true);
  CHECK_THROWS_WITH_AS(op_with_forward(x, 1, 1, [](Ctx& c) { c.out()(0, 0) = c.in(0)(2, 3); }),
                       doctest::Contains("misused: element (2, 3) is outside the 2x3 input 0"), Error);
  CHECK_THROWS_WITH_AS(op_with_forward(x, 1, 1, [](Ctx& c) { c.out()(0, 0) = c.in(1)(0, 0); }),
                       doctest::Contains("misused: input 1 requested, the op has 1 input"), Error);
  CHECK_THROWS_AS(op_with_forward(x, 2, 1, [](Ctx& c) { c.out() = c.in(0).col(3); }), Error);
  CHECK_THROWS_AS(op_with_forward(x, 1, 3, [](Ctx& c) { c.out() = c.in(0).row(2); }), Error);
  CHECK_THROWS_AS(op_with_forward(x, 2, 2, [](Ctx& c) { c.out() = c.in(0).block(0, 2, 2, 2); }), Error);
  CHECK_THROWS_AS(op_with_forward(x, 1, 1, [](Ctx& c) { c.out()(0, 0) = c.in(0)[6]; }), Error);
}

TEST_CASE("a backward that adds an adjoint of the wrong shape throws during backward, naming the op") {
  Tape<double> t;
  Var<double> x = t.leaf(Md::Ones(2, 3), true);
  Var<double> y = op_with_backward(x, [](Ctx& c) { c.grad_in(0) += c.grad_out().transpose(); });
  CHECK_THROWS_WITH_AS(t.backward(sum(y)), doctest::Contains("misused: a 3x2 result added to the 2x3 input adjoint 0"),
                       Error);
  t.reset();
  x = t.leaf(Md::Ones(2, 3), true);
  y = op_with_backward(x, [](Ctx& c) { c.grad_in(0).array() -= c.grad_out().array().rowwise().sum(); });
  CHECK_THROWS_WITH_AS(t.backward(sum(y)), doctest::Contains("a 2x1 result subtracted from"), Error);
  t.reset();
  x = t.leaf(Md::Ones(2, 3), true);
  y = op_with_backward(x, [](Ctx& c) { c.grad_in(0)(0, 3) += c.grad_out()(0, 0); });
  CHECK_THROWS_WITH_AS(t.backward(sum(y)), doctest::Contains("element (0, 3) is outside the 2x3 input adjoint 0"),
                       Error);
  t.reset();
  x = t.leaf(Md::Ones(2, 3), true);
  y = op_with_backward(x, [](Ctx& c) { c.grad_in(0)(0, 0) += c.grad_out()(2, 0); });
  CHECK_THROWS_WITH_AS(t.backward(sum(y)), doctest::Contains("outside the 2x3 output adjoint"), Error);
}

TEST_CASE("correct use of every view passes gradcheck") {
  // y = [x1 .* x0(:, 0), 2 x0(:, 1:)] written column by column and element by element.
  auto op = [](Var<double> x0, Var<double> x1) {
    return custom_op(
        x0.tape(), "columns", {x0, x1}, x0.rows(), x0.cols(),
        [](Ctx& c) {
          c.out().setZero();
          c.out().col(0) = c.in(0).col(0).cwiseProduct(c.in(1));
          const Index n = c.out().rows(), m = c.out().cols();
          c.out().block(0, 1, n, m - 1) = 2.0 * c.in(0).block(0, 1, n, m - 1);
          c.out()(0, 0) += 0.0;
        },
        [](Ctx& c) {
          const Index n = c.out_value().rows(), m = c.out_value().cols();
          if (c.needs(0)) {
            c.grad_in(0).col(0) += c.grad_out().col(0).cwiseProduct(c.in(1));
            c.grad_in(0).block(0, 1, n, m - 1).array() += 2.0 * c.grad_out().block(0, 1, n, m - 1).array();
          }
          if (c.needs(1))
            for (Index i = 0; i < n; ++i) c.grad_in(1)(i, 0) += c.grad_out()(i, 0) * c.in(0)(i, 0);
        });
  };
  Rng rng(31);
  Param<double> a("a", rng.normal_matrix<double>(4, 3)), b("b", rng.normal_matrix<double>(4, 1));
  GradcheckResult r = gradcheck({&a, &b}, [&](Tape<double>& t) { return op(t.param(a), t.param(b)); });
  INFO(r.worst << " " << r.error);
  CHECK(r.pass);
  Tape<double> t;
  Var<double> y = op(t.param(a), t.param(b));
  Md expected(4, 3);
  expected << a.value.col(0).cwiseProduct(b.value), 2.0 * a.value.rightCols(2);
  CHECK_MAT_NEAR(y.value(), expected, 1e-15);
}

TEST_CASE("a custom op's name and negative shapes are checked before the forward runs") {
  Tape<double> t;
  Var<double> x = t.leaf(Md::Ones(1, 1), true);
  bool ran = false;
  CHECK_THROWS_WITH_AS(custom_op(t, "negative", {x}, -1, 2, [&](Ctx&) { ran = true; }, [](Ctx&) {}),
                       doctest::Contains("custom_op 'negative': negative output shape -1x2"), Error);
  CHECK_FALSE(ran);
}

TEST_CASE("an output element the forward leaves unwritten is NaN, and anomaly mode names the op") {
  Tape<double> t;
  Var<double> x = t.leaf(Md::Ones(2, 2), true);
  Var<double> y = op_with_forward(x, 2, 2, [](Ctx& c) { c.out().col(0) = c.in(0).col(0); });
  CHECK(y.value().col(0).allFinite());
  CHECK(y.value().col(1).array().isNaN().all());
  t.set_anomaly(true);
  CHECK_THROWS_WITH_AS(op_with_forward(x, 2, 2, [](Ctx& c) { c.out()(0, 0) = 1; }),
                       doctest::Contains("op 'misused'"), AnomalyError);
}
