#pragma once
// Each `koop` subcommand adds itself to the CLI11 app and, when chosen, sets `run` to the work it does.

#include <CLI/CLI.hpp>

#include <functional>

namespace koop::cli {

/// The chosen subcommand's work; returns the exit status.
using Runner = std::function<int()>;

/// `koop gradcheck`: checks every registered op's gradient.
void add_gradcheck(CLI::App& app, Runner& run);
/// `koop train`: trains a policy.
void add_train(CLI::App& app, Runner& run);
/// `koop eval`: evaluates a checkpoint.
void add_eval(CLI::App& app, Runner& run);
/// `koop bench SUITE`: runs a benchmark suite.
void add_bench(CLI::App& app, Runner& run);
/// `koop plot RUN_DIR...`: draws learning curves to PNG or SVG.
void add_plot(CLI::App& app, Runner& run);
/// `koop sweep`: runs a grid of training runs, N at a time, resumable, shared out over MPI ranks.
void add_sweep(CLI::App& app, Runner& run);
/// `koop render`: draws a policy's rollout to PNG frames, a GIF or an MP4.
void add_render(CLI::App& app, Runner& run);
/// `koop envcheck`: drives envs with hostile actions and counts non-finite output.
void add_envcheck(CLI::App& app, Runner& run);
/// `koop export`: writes a checkpoint's policy as a standalone C++ header.
void add_export(CLI::App& app, Runner& run);

/// `koop imitate`: behaviour-clones a value-iteration expert on a pendulum into a checkpoint.
void add_imitate(CLI::App& app, Runner& run);
/// `koop cost-to-go CHECKPOINT`: draws a Koopman policy's cost-to-go beside the value-iteration ground truth.
void add_cost_to_go(CLI::App& app, Runner& run);

}  // namespace koop::cli
