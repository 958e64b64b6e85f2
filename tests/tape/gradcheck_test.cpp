// gradcheck itself: every registered op passes, and a wrong backward rule is caught.

#include <doctest/doctest.h>

#include <sstream>
#include <string>

#include "koop/tape/custom_op.hpp"
#include "koop/tape/gradcheck.hpp"
#include "koop/tape/ops.hpp"

using namespace koop;
using Md = Matrix<double>;

TEST_CASE("every op of the tape passes gradcheck") {
  GradcheckRegistry registry;
  register_tape_cases(registry);
  CHECK(registry.cases().size() >= 50);
  for (const GradcheckCase& c : registry.cases()) {
    for (std::uint64_t seed : {1, 2}) {
      GradcheckOptions o;
      o.seed = seed;
      GradcheckResult r = c.run(o);
      INFO(c.name << " seed " << seed << ": " << r.worst << " " << r.error);
      CHECK(r.pass);
      CHECK(r.repeat_ok);
      CHECK(r.linear_ok);
      CHECK(r.elements > 0);
    }
  }
}

TEST_CASE("gradcheck catches a wrong backward rule and names the element") {
  Rng rng(1);
  Param<double> x("x", rng.normal_matrix<double>(2, 2));
  auto wrong_square = [](Var<double> v) {
    return custom_op<double>(
        v.tape(), "wrong_square", {v}, v.rows(), v.cols(),
        [](OpContext<double>& c) { c.out() = c.in(0).array().square().matrix(); },
        [](OpContext<double>& c) { c.grad_in(0).array() += c.in(0).array() * c.grad_out().array(); });  // missing 2x
  };
  GradcheckResult r = gradcheck({&x}, [&](Tape<double>& t) { return wrong_square(t.param(x)); });
  CHECK_FALSE(r.pass);
  CHECK(r.max_abs_err > 1e-3);
  CHECK(r.worst.find("x[") == 0);
  CHECK(r.repeat_ok);
  // A user's own check names its shapes and prints as one line.
  CHECK(r.shapes == "2x2 -> 2x2");
  std::ostringstream line;
  line << r;
  CHECK(line.str().find("2x2 -> 2x2: FAIL (4 elements, max abs err ") == 0);
  CHECK(line.str().find("; worst element x[") != std::string::npos);
}

TEST_CASE("a passing user check prints its shapes and pass") {
  Param<double> w("w", Md::Constant(3, 2, 0.5));
  GradcheckResult r = gradcheck({&w}, [&](Tape<double>& t) { return tanh(matmul(t.constant(Md::Ones(4, 3)), t.param(w))); });
  CHECK(r.pass);
  CHECK(to_string(r).find("3x2 -> 4x2: pass (6 elements") == 0);
}

TEST_CASE("gradcheck catches a backward rule that is not linear in the seed") {
  Param<double> x("x", Md::Constant(2, 1, 0.3));
  auto affine_in_seed = [](Var<double> v) {
    return custom_op<double>(
        v.tape(), "biased", {v}, v.rows(), v.cols(), [](OpContext<double>& c) { c.out() = c.in(0); },
        [](OpContext<double>& c) { c.grad_in(0).array() += c.grad_out().array() + 0.1; });
  };
  GradcheckResult r = gradcheck({&x}, [&](Tape<double>& t) { return affine_in_seed(t.param(x)); });
  CHECK_FALSE(r.pass);
  CHECK_FALSE(r.linear_ok);
}

TEST_CASE("gradcheck reports a function that throws or is not finite, and restores the parameters") {
  Param<double> x("x", Md::Constant(2, 2, -1.0));
  GradcheckResult r = gradcheck({&x}, [&](Tape<double>& t) { return log(t.param(x)); });
  CHECK_FALSE(r.pass);
  CHECK(r.error.find("not finite") != std::string::npos);
  GradcheckResult r2 = gradcheck({&x}, [&](Tape<double>& t) { return matmul(t.param(x), t.constant(Md::Ones(3, 3))); });
  CHECK_FALSE(r2.pass);
  CHECK(r2.error.find("matmul") != std::string::npos);
  CHECK(x.value.isApprox(Md::Constant(2, 2, -1.0)));
}

TEST_CASE("the registry refuses duplicate names and finds cases by name") {
  GradcheckRegistry registry;
  register_tape_cases(registry);
  CHECK(registry.find("solve_spd[guarded]") != nullptr);
  CHECK(registry.find("no such op") == nullptr);
  CHECK_THROWS_AS(registry.add(*registry.find("matmul")), Error);
}
