// The list of bench suites. A new suite adds its entry here and its file to CMakeLists.txt.

#include "tools/bench/harness.hpp"

namespace koop::bench {

int run_tape(const SuiteOptions& o);
int run_envs(const SuiteOptions& o);
int run_koopman(const SuiteOptions& o);
int run_sac(const SuiteOptions& o);

std::vector<Suite> suites() {
  return {
      {"tape", "per-node cost of tiny ops, guarded solves, MLP forward+backward vs hand-written Eigen", run_tape},
      {"envs", "env steps/s with random actions vs the raw physics step, VecEnv on 1 and 2 threads", run_envs},
      {"koopman", "Koopman policy forward, cached act and training step, next to PyTorch with --torch", run_koopman},
      {"sac", "SAC gradient steps/s at the locomotion sizes, next to the same matrix products in bare Eigen", run_sac},
  };
}

}  // namespace koop::bench
