#pragma once
// Wall-clock intervals for the timing columns of runs and benchmarks.

#include <chrono>

namespace koop {

/// Seconds of the steady clock since t0.
inline double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace koop
