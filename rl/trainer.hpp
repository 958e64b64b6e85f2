#pragma once
// The outer training loop behind `koop train`: a run directory with the resolved config, one metrics row per
// iteration, atomic checkpoints (latest and best), a summary, exact resume and a clean stop on request.

#include <atomic>
#include <functional>
#include <optional>
#include <string>

#include "koop/rl/config.hpp"
#include "koop/rl/evaluate.hpp"
#include "koop/rl/ppo.hpp"
#include "koop/rl/run.hpp"

namespace koop::rl {

struct TrainerOptions {
  std::string out_dir;
  bool force = false;   ///< replace a run already in out_dir
  bool resume = false;  ///< continue the run in out_dir from its latest checkpoint
  const std::atomic<bool>* stop = nullptr;  ///< set (e.g. by SIGINT) to stop after the current iteration
  /// Called with the run after each iteration's update, before the run is checked and saved (tests use it to
  /// break a run on purpose).
  std::function<void(Run&)> inspect;
};

/// Where the run is, for progress displays.
struct TrainProgress {
  int iteration = 0, num_iterations = 0;
  std::int64_t env_steps = 0, total_steps = 0;
  double elapsed_seconds = 0;
  double steps_per_second = 0;  ///< over this session
  double recent_return = NAN;   ///< mean of the last finished episodes (NaN before the first)
};

struct TrainSummary {
  int iterations = 0;
  std::int64_t env_steps = 0;
  double wall_seconds = 0;
  double steps_per_second = 0;
  double best_return = NAN;
  double final_return = NAN;
  bool interrupted = false;
  int skipped_updates = 0;  ///< over the whole run (resumed sessions included), like the two counts below
  std::int64_t guard_events = 0;       ///< guarded solves or Riccati steps that took their fallback
  std::int64_t non_finite_events = 0;  ///< guard events of those that met a non-finite value or adjoint
  bool diverged = false;  ///< the policy diverged; the run ended there, its checkpoints hold its last finite state
  std::string divergence;  ///< the iteration and the cause, when diverged
  EvalResult eval;  ///< deterministic episodes after training (none if eval_episodes is 0, on a stop or a divergence)
  std::vector<std::string> checkpoints;  ///< the checkpoints written, relative to out_dir; each loads and acts finitely
  std::string out_dir;
};

/// Called after every iteration.
using IterationCallback = std::function<void(const IterationStats&, const TrainProgress&)>;

/// Trains according to `config` into options.out_dir, which it holds locked for the whole run. Throws koop::Error
/// for bad input (settings out of range, a directory that is not a run's or is in use, an existing run without
/// --force or --resume, a checkpoint that does not fit) before touching any file. A resume continues the
/// checkpoint's run with `config`, which may differ from it only in ppo.total_steps or sac.total_steps (the new
/// length of the run, at least the steps already done) and train.threads; config.toml then records the new values.
TrainSummary train(const TrainConfig& config, const TrainerOptions& options, const IterationCallback& on_iteration);

/// What DIR/summary.json says (the fields above but eval's per-episode lists and the checkpoints); nullopt when
/// there is no readable summary. Used by --resume and by `koop sweep`.
std::optional<TrainSummary> read_summary(const std::string& dir);

/// The resolved config of the run in `dir` (for --resume).
TrainConfig load_run_config(const std::string& dir);

/// The metrics.csv columns, in order.
const std::vector<std::string>& metric_columns();

}  // namespace koop::rl
