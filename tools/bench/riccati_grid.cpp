#include "tools/bench/riccati_grid.hpp"

#include <benchmark/benchmark.h>

#include <fmt/format.h>

#include "koop/koopman/koopman_lqr.hpp"

namespace koop::bench {

namespace {

using koopman::KoopmanLqr;

constexpr Index kStateDim = 8, kActionDim = 2, kHidden = 32;

/// Multiply-adds of one call, counted from the products each implementation makes (k latent, m controls, T steps;
/// lower-order terms of the m x m solves kept, elementwise work, transposes and the tanh of phi left out):
///   dense step forward   2k^3 (S A, A^T (S A)) + 3mk^2 (B^T S, B^T (S A), (B^T S A)^T K) + k^2 (A^T s)
///   block step forward   4k^2 (S A, A^T (S A))  + 2mk^2 (B^T S, (B^T S A)^T K) + 2mk ((B^T S) A) + 2k (A^T s)
///   both, forward        + m^2 k (B^T S B) + m^2 (k + 1) (the solve) + m^3 / 6 (Cholesky) + 2mk (B^T s, K^T v)
///   dense step backward  4k^3 (the adjoints of S A and A^T (S A)) + 6mk^2 + 2k^2 + 4mk
///   block step backward  6k^2 (A P, (A P) A^T, A-bar's dot products) + 4mk^2 + 4k + 8mk
///   both, backward       + 2m^2 (k + 1) (the transposed solve, dM) + 2m^2 k (dM's products)
/// plus phi (8 -> 32 -> 32 -> k, one state): 8*32 + 32*32 + 32k forward, 8*32 + 2*32*32 + 2*32k backward, and
/// u = k0 - K0 phi: mk.
double multiply_adds(bool block, bool backward, double k, double m, double horizon) {
  const double h = static_cast<double>(kHidden), n = static_cast<double>(kStateDim);
  double fwd = block ? 4 * k * k + 2 * m * k * k + 2 * m * k + 2 * k : 2 * k * k * k + 3 * m * k * k + k * k;
  fwd += m * m * k + m * m * (k + 1) + m * m * m / 6 + 2 * m * k;
  double total = horizon * fwd + n * h + h * h + h * k + m * k;
  if (!backward) return total;
  double bwd = block ? 6 * k * k + 4 * m * k * k + 4 * k + 8 * m * k
                     : 4 * k * k * k + 6 * m * k * k + 2 * k * k + 4 * m * k;
  bwd += 2 * m * m * (k + 1) + 2 * m * m * k;
  return total + horizon * bwd + n * h + 2 * h * h + 2 * h * k + m * k;
}

KoopmanLqr<float>::Def grid_def(Index latent, int horizon, bool block) {
  KoopmanLqr<float>::Def d;
  d.state_dim = kStateDim;
  d.action_dim = kActionDim;
  d.latent_dim = latent;
  d.horizon = horizon;
  d.phi_hidden = {kHidden, kHidden};
  d.decoder_hidden = {kHidden, kHidden};
  if (block) d.dynamics = koopman::Dynamics::BlockDiagonal;
  return d;
}

/// The differentiable policy forward for one state with nothing cached (phi, the recursion, u), and with
/// `backward` the backward pass of mean(u^2) into every parameter.
void grid_case(benchmark::State& state, Index latent, int horizon, bool block, bool backward) {
  Rng rng(11);
  KoopmanLqr<float> policy("policy", grid_def(latent, horizon, block), rng);
  const Matrix<float> x = rng.normal_matrix<float>(1, kStateDim);
  Tape<float> t;
  for (auto _ : state) {
    Var<float> u = policy.policy(t, t.constant(x));
    if (backward) t.backward(mean(square(u)));
    benchmark::DoNotOptimize(u.value().data());
    t.reset();
  }
}

}  // namespace

std::vector<GridCase> riccati_grid() {
  std::vector<GridCase> out;
  for (Index k : {16, 32, 64, 128, 256})
    for (int horizon : {5, 20, 50})
      for (bool backward : {false, true})
        for (bool block : {false, true}) {
          const std::string suffix = fmt::format("k{}_T{}_{}", k, horizon, backward ? "fwdbwd" : "fwd");
          const double flops = 2 * multiply_adds(block, backward, static_cast<double>(k),
                                                 static_cast<double>(kActionDim), horizon);
          out.push_back({(block ? "block_" : "dense_") + suffix, "dense_" + suffix, flops,
                         [k, horizon, block, backward](benchmark::State& s) {
                           grid_case(s, k, horizon, block, backward);
                         }});
        }
  return out;
}

}  // namespace koop::bench
