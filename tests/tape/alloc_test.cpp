// Arena reuse: once a computation has run, running it again (forward, backward, reset) allocates nothing.
// malloc is interposed to count every heap allocation, including Eigen's and the standard library's.

#include <doctest/doctest.h>

#include <cstdlib>

#include "tape/ops.hpp"
#include "tape/rng.hpp"

extern "C" {
void* __libc_malloc(size_t);
void* __libc_calloc(size_t, size_t);
void* __libc_realloc(void*, size_t);
void* __libc_memalign(size_t, size_t);
}

namespace {
std::size_t g_allocations = 0;
}

extern "C" {
void* malloc(size_t n) {
  ++g_allocations;
  return __libc_malloc(n);
}
void* calloc(size_t n, size_t s) {
  ++g_allocations;
  return __libc_calloc(n, s);
}
void* realloc(void* p, size_t n) {
  ++g_allocations;
  return __libc_realloc(p, n);
}
void* aligned_alloc(size_t a, size_t n) {
  ++g_allocations;
  return __libc_memalign(a, n);
}
int posix_memalign(void** out, size_t a, size_t n) {
  ++g_allocations;
  *out = __libc_memalign(a, n);
  return *out ? 0 : 12;
}
}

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
  const std::size_t before = g_allocations;
  iteration(t, p, x);
  iteration(t, p, x);
  CHECK(g_allocations - before == 0);
}

TEST_CASE("the counter sees allocations (the test can fail)") {
  const std::size_t before = g_allocations;
  Matrix<double> m(16, 16);
  m.setZero();
  CHECK(g_allocations > before);
}
