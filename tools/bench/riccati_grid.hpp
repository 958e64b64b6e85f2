#pragma once
// The Riccati grid of `koop bench koopman`: the policy forward and forward+backward, dense A against block-diagonal
// A, at k 16..256 and T 5, 20, 50, with the multiply-adds of each case counted analytically.

#include <functional>
#include <string>
#include <vector>

namespace benchmark {
class State;
}

namespace koop::bench {

/// One case of the grid.
struct GridCase {
  std::string name;        ///< e.g. block_k64_T50_fwdbwd
  std::string torch_name;  ///< the PyTorch case it is compared with (the dense twin, for block cases too)
  double flops;            ///< floating-point operations per call: 2 x the multiply-adds counted
  std::function<void(benchmark::State&)> run;
};

/// The grid, dense and block cases of the same (k, T) next to each other.
std::vector<GridCase> riccati_grid();

}  // namespace koop::bench
