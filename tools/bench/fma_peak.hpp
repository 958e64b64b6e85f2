#pragma once
// The cores' arithmetic peak in float: what a product's or an update's GFLOP/s is read against.

#include <string>

namespace koop::bench {

/// A measured multiply-add peak.
struct FmaPeak {
  int threads = 1;
  int lanes = 1;       ///< floats per vector of the build's widest vector type
  double gflops = 0;   ///< 2 flops per multiply-add, all threads together
};

/// Runs `threads` threads of independent register-only multiply-add chains over full vectors for about `seconds`
/// and returns the rate they reach together. No memory traffic, so it is the ceiling of any float kernel.
FmaPeak fma_peak(int threads, double seconds);

/// "AVX-512" / "AVX" / "SSE": the vector width the peak was measured at, for tables.
std::string vector_isa_name();

}  // namespace koop::bench
