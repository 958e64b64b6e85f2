// Arena reuse: once a computation has run, running it again (forward, backward, reset) allocates nothing.
// Every heap allocation is counted, including Eigen's and the standard library's.

#include <doctest/doctest.h>

#include "alloc_counter.hpp"
#include "koop/tape/ops.hpp"
#include "koop/core/rng.hpp"

using namespace koop;

namespace {

/// One training-like iteration: an MLP, a guarded solve, a loss, backward, reset.
template <class S>
void iteration(Tape<S>& t, std::vector<Param<S>>& p, const Matrix<S>& x) {
  Var<S> h = t.constant(x);
  h = tanh(affine(h, t.param(p[0]), t.param(p[1])));
  h = affine(h, t.param(p[2]), t.param(p[3]));
  Var<S> m = add(matmul(transpose(t.param(p[4])), t.param(p[4])), t.filled(3, 3, S(0.1)));
  Var<S> k = solve_spd(m, transpose(slice(h, 0, 0, 2, 3)));
  Var<S> loss = add(mean(square(h)), sum(k));
  t.backward(loss);
  t.reset();
}

}  // namespace

TEST_CASE_TEMPLATE("a second identical iteration allocates nothing", S, float, double) {
  Rng rng(1);
  std::vector<Param<S>> p;
  p.emplace_back("w0", rng.normal_matrix<S>(8, 32, 0.3));
  p.emplace_back("b0", rng.normal_matrix<S>(1, 32));
  p.emplace_back("w1", rng.normal_matrix<S>(32, 3, 0.3));
  p.emplace_back("b1", rng.normal_matrix<S>(1, 3));
  p.emplace_back("a", rng.normal_matrix<S>(3, 3));
  Matrix<S> x = rng.normal_matrix<S>(64, 8);
  Tape<S> t;
  iteration(t, p, x);  // warm-up: the arena grows
  const std::size_t before = test::heap_allocations();
  iteration(t, p, x);
  iteration(t, p, x);
  CHECK(test::heap_allocations() - before == 0);
}

TEST_CASE("the counter sees allocations (the test can fail)") {
  const std::size_t before = test::heap_allocations();
  Matrix<double> m(16, 16);
  m.setZero();
  CHECK(test::heap_allocations() > before);
}
