// The real-time path: once warm, act() makes no heap allocation, with dense and block-diagonal dynamics.

#include <doctest/doctest.h>

#include <vector>

#include "alloc_counter.hpp"
#include "koop/koopman/koopman_lqr.hpp"

using namespace koop;
using namespace koop::koopman;

TEST_CASE_TEMPLATE("act allocates nothing once warm", S, float, double) {
  for (Index hidden : {32, 256})
  for (Dynamics dynamics : {Dynamics::Dense, Dynamics::BlockDiagonal}) {
    Rng rng(1);
    typename KoopmanLqr<S>::Def d;
    d.state_dim = 8;
    d.action_dim = 2;
    d.phi_hidden = {hidden, hidden};
    d.dynamics = dynamics;
    KoopmanLqr<S> policy("k", d, rng);
    std::vector<S> x(8, S(0.1)), u(2);
    policy.act(x, u);  // warm-up: builds the cache and the workspace
    const std::size_t before = test::heap_allocations();
    for (int i = 0; i < 100; ++i) {
      x[static_cast<std::size_t>(i % 8)] = static_cast<S>(i) * S(0.01);
      policy.act(x, u);
    }
    CHECK(test::heap_allocations() == before);
  }
}

TEST_CASE_TEMPLATE("a forward and backward pass on a warm tape allocates nothing, dense or block-diagonal", S, float,
                   double) {
  for (Dynamics dynamics : {Dynamics::Dense, Dynamics::BlockDiagonal}) {
    Rng rng(2);
    typename KoopmanLqr<S>::Def d;
    d.state_dim = 6;
    d.action_dim = 2;
    d.latent_dim = 9;  // four 2x2 blocks and a real eigenvalue
    d.horizon = 7;
    d.dynamics = dynamics;
    d.max_eigen_magnitude = 0.95;
    KoopmanLqr<S> policy("k", d, rng);
    const Matrix<S> x = rng.normal_matrix<S>(16, 6), u = rng.normal_matrix<S>(16, 2), xn = rng.normal_matrix<S>(16, 6);
    Tape<S> t;
    auto step = [&] {
      Transitions<S> batch{t.constant(x), t.constant(u), t.constant(xn)};
      KoopmanForward<S> f = policy.forward(t, batch.x);
      t.backward(mean(square(f.u)) + policy.fit_loss(t, batch, &f) + policy.matrix_norm_loss(t));
      t.reset();
    };
    for (int i = 0; i < 3; ++i) step();  // warm-up: the arena, the parameters' gradients
    const std::size_t before = test::heap_allocations();
    for (int i = 0; i < 10; ++i) step();
    CHECK(test::heap_allocations() == before);
  }
}
