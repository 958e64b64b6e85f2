#pragma once
// `koop bench mpc`: one action of the Koopman policy against differentiable MPC (box-constrained iLQR) with
// network dynamics, on MpcPendulum's sizes (the paper's Fig. 2 c).

#include <string>

#include "tools/bench/harness.hpp"

namespace koop::cli {

/// Runs the sweep, prints the table (and writes JSON with --json, and with a plot path the paper's Fig. 2 c:
/// milliseconds per action on a log scale over k, one panel per T, as PNG or SVG); returns the exit status.
int run_bench_mpc(const bench::SuiteOptions& options, const std::string& plot_path = "");

/// The line `koop bench --list` shows for the suite.
inline constexpr const char* kBenchMpcDescription =
    "one action: Koopman policy (k, T swept) vs differentiable MPC (iLQR, NN dynamics) at 32 and 128 iterations";

}  // namespace koop::cli
