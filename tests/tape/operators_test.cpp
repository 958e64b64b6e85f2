// The user's spelling of the op set: arithmetic operators (elementwise, broadcasting, scalars on either side),
// sin and cos, concat with the parts listed inline, and a Tape that shows users only the user face.

#include <doctest/doctest.h>

#include <cmath>

#include "approx.hpp"
#include "koop/tape/gradcheck.hpp"
#include "koop/tape/op_builder.hpp"
#include "koop/tape/ops.hpp"
#include "koop/core/rng.hpp"

using namespace koop;
using Md = Matrix<double>;

namespace {

/// Same shape and the same bits.
template <class S>
bool identical(const ConstMatMap<S>& x, const ConstMatMap<S>& y) {
  return x.rows() == y.rows() && x.cols() == y.cols() && (x.array() == y.array()).all();
}

}  // namespace

TEST_CASE_TEMPLATE("a * b and a / b are mul and div, with their broadcasting", S, float, double) {
  using M = Matrix<S>;
  Rng rng(21);
  Tape<S> t;
  Var<S> A = t.constant(rng.normal_matrix<S>(5, 3)), B = t.constant(rng.uniform_matrix<S>(5, 3, 0.5, 2));
  Var<S> R = t.constant(rng.uniform_matrix<S>(1, 3, 0.5, 2)), C = t.constant(rng.uniform_matrix<S>(5, 1, 0.5, 2));
  Var<S> one = t.scalar(S(2.5));
  CHECK(identical<S>((A * B).value(), mul(A, B).value()));
  CHECK(identical<S>((A / B).value(), div(A, B).value()));
  CHECK(identical<S>((A * R).value(), mul(A, R).value()));
  CHECK(identical<S>((C * A).value(), mul(C, A).value()));
  CHECK(identical<S>((A / R).value(), div(A, R).value()));
  CHECK(identical<S>((A / C).value(), div(A, C).value()));
  CHECK(identical<S>((one / A).value(), div(one, A).value()));
  CHECK_THROWS_AS(C * R, Error);  // an outer product only through broadcast_to
  CHECK((broadcast_to(C, 5, 3) * R).cols() == 3);
  const M a = A.value(), r = R.value();
  CHECK_MAT_NEAR((A * R).value(), M(a.array().rowwise() * r.row(0).array()), 0);
  CHECK_THROWS_WITH_AS(A * t.constant(M::Ones(2, 3)), doctest::Contains("mul: shapes 5x3 and 2x3"), Error);
  CHECK_THROWS_WITH_AS(A / t.constant(M::Ones(5, 2)), doctest::Contains("div: shapes 5x3 and 5x2"), Error);
}

TEST_CASE_TEMPLATE("scalars stand on either side of every arithmetic operator", S, float, double) {
  using M = Matrix<S>;
  Tape<S> t;
  const M a{{S(1), S(2), S(-4)}};
  Var<S> A = t.constant(a);
  CHECK_MAT_NEAR((S(1) - A).value(), M(S(1) - a.array()), 0);
  CHECK_MAT_NEAR((2.0 - A).value(), M(S(2) - a.array()), 0);
  CHECK_MAT_NEAR((2.0 / A).value(), M(S(2) / a.array()), 0);
  CHECK_MAT_NEAR((2 * A).value(), M(S(2) * a.array()), 0);
  CHECK_MAT_NEAR((3.0 + A).value(), M(S(3) + a.array()), 0);
  CHECK_MAT_NEAR((A - 1).value(), M(a.array() - S(1)), 0);
  CHECK_MAT_NEAR((A * 0.5).value(), M(S(0.5) * a.array()), 0);
  CHECK_MAT_NEAR((A / 4).value(), M(a.array() / S(4)), 0);
  CHECK_MAT_NEAR((-A).value(), M(-a), 0);
  CHECK(std::string((1.0 - A).op()) == "rsub");
  CHECK(std::string((1.0 / A).op()) == "rdiv");
  CHECK(std::string((-A).op()) == "neg");
}

TEST_CASE("compound assignment records the same nodes as the operators") {
  Tape<double> t;
  const Md a{{1.0, 2.0}}, b{{4.0, 8.0}};
  Var<double> av = t.constant(a), bv = t.constant(b);
  Var<double> x = av;
  x += bv;
  x *= bv;
  x -= 1.0;
  x /= 2.0;
  x -= av;
  x /= bv;
  x += 3.0;
  x *= 2.0;
  Md e = a + b;
  e = e.cwiseProduct(b);
  e = (e.array() - 1.0).matrix() * 0.5;
  e = (e - a).cwiseQuotient(b);
  e = (e.array() + 3.0).matrix() * 2.0;
  CHECK_MAT_NEAR(x.value(), e, 1e-15);
  CHECK(std::string(x.op()) == "scale");
}

TEST_CASE("the operators' gradients pass gradcheck, broadcast and scalar-left forms included") {
  Rng rng(22);
  Param<double> a("a", rng.normal_matrix<double>(4, 3)), row("row", rng.uniform_matrix<double>(1, 3, 0.5, 2));
  Param<double> col("col", rng.uniform_matrix<double>(4, 1, 0.5, 2)), s("s", rng.uniform_matrix<double>(1, 1, 0.5, 2));
  const std::vector<Param<double>*> params = {&a, &row, &col, &s};
  GradcheckResult r = gradcheck(params, [&](Tape<double>& t) {
    Var<double> A = t.param(a), R = t.param(row), C = t.param(col), s1 = t.param(s);
    return A * R / C + (2.0 - A) * s1 - 3.0 / (C * C + 1.0) + 0.5 * A / R - s1 / (A * A + 1.0);
  });
  INFO(r.worst << " " << r.error);
  CHECK(r.pass);
  CHECK(r.linear_ok);
  CHECK(r.elements == 12 + 3 + 4 + 1);
}

TEST_CASE_TEMPLATE("sin and cos match the standard library", S, float, double) {
  using M = Matrix<S>;
  Rng rng(23);
  Tape<S> t;
  const M x = rng.normal_matrix<S>(3, 4) * S(3);
  CHECK_MAT_NEAR(sin(t.constant(x)).value(), M(x.array().sin()), 0);
  CHECK_MAT_NEAR(cos(t.constant(x)).value(), M(x.array().cos()), 0);
}

TEST_CASE("sin, cos and the scalar-left ops are registered gradcheck cases and pass") {
  GradcheckRegistry registry;
  register_tape_cases(registry);
  for (const char* name : {"sin", "cos", "rsub", "rdiv", "div[col]", "div[scalar]"}) {
    const GradcheckCase* c = registry.find(name);
    REQUIRE_MESSAGE(c != nullptr, name);
    GradcheckResult r = c->run({});
    INFO(name << ": " << r.worst << " " << r.error);
    CHECK(r.pass);
  }
  Rng rng(24);
  Param<double> x("x", rng.normal_matrix<double>(2, 3));
  GradcheckResult r = gradcheck({&x}, [&](Tape<double>& t) { return sin(t.param(x)) * cos(2.0 * t.param(x)); });
  CHECK(r.pass);
}

TEST_CASE("concat takes its parts listed inline, without template arguments") {
  Tape<double> t;
  Var<double> a = t.constant(Md{{1.0, 2.0}}), b = t.constant(Md{{3.0, 4.0}}), c = t.constant(Md{{5.0}});
  CHECK_MAT_NEAR(concat({a, b}, Dim::Rows).value(), (Md{{1.0, 2.0}, {3.0, 4.0}}), 0);
  CHECK_MAT_NEAR(concat({a, b, c}, Dim::Cols).value(), (Md{{1.0, 2.0, 3.0, 4.0, 5.0}}), 0);
  CHECK_MAT_NEAR(concat<double>({a, c}, Dim::Cols).value(), (Md{{1.0, 2.0, 5.0}}), 0);
  const std::vector<Var<double>> parts = {b, a};
  CHECK_MAT_NEAR(concat(parts, Dim::Rows).value(), (Md{{3.0, 4.0}, {1.0, 2.0}}), 0);
  CHECK_THROWS_WITH_AS(concat({a, c}, Dim::Rows), doctest::Contains("concat: part 1x1 does not fit"), Error);
}

namespace {
// The op author's calls: none of them is part of the user's Tape.
template <class T>
concept records_raw_nodes = requires(T& t, Var<double> v) { t.make("x", 1, 1, {v}); };
template <class T>
concept writes_values = requires(T& t, Var<double> v) { t.out(v); };
template <class T>
concept writes_adjoints = requires(T& t, Var<double> v) { t.adj(v); };
template <class T>
concept registers_rules = requires(T& t, Var<double> v) { t.rule(v, [](auto&) {}); };
template <class T>
concept lends_scratch = requires(T& t) { t.scratch(4); };
template <class T>
concept mutates_guard_stats = requires(T& t) { t.guard_stats_mut(); };
template <class T>
concept shows_nodes = requires(T& t, Var<double> v) { t.node(v); };
template <class T>
concept shows_inputs = requires(T& t, Var<double> v) { t.input(v, 0); };
}  // namespace

TEST_CASE("the user's Tape records, differentiates and reports; writing ops goes through OpBuilder") {
  static_assert(!records_raw_nodes<Tape<double>>);
  static_assert(!writes_values<Tape<double>>);
  static_assert(!writes_adjoints<Tape<double>>);
  static_assert(!registers_rules<Tape<double>>);
  static_assert(!lends_scratch<Tape<double>>);
  static_assert(!mutates_guard_stats<Tape<double>>);
  static_assert(!shows_nodes<Tape<double>>);
  static_assert(!shows_inputs<Tape<double>>);
  static_assert(records_raw_nodes<OpBuilder<double>> && writes_values<OpBuilder<double>>);
  static_assert(writes_adjoints<OpBuilder<double>> && lends_scratch<OpBuilder<double>>);
  Tape<double> t;
  Var<double> x = t.constant(Md::Ones(2, 2));
  CHECK(std::string(x.op()) == "const");
  CHECK(x.guard_lambda() == 0);
}
