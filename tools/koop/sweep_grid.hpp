#pragma once
// The grid of a `koop sweep`: env x policy x --set values x seed, read from the command line and a TOML file,
// expanded into one `koop train` run each, and the table of results over the seeds of each setting.

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace koop::cli {

/// One --set key with the values the sweep tries.
struct SweepAxis {
  std::string key;
  std::vector<std::string> values;
};

/// What a sweep runs; every run gets `config`, `steps` and each axis' value in turn.
struct SweepGrid {
  std::vector<std::string> envs, policies;
  std::vector<SweepAxis> axes;
  std::vector<std::int64_t> seeds;
  std::string config;       ///< a --config for every run ("" for none)
  std::int64_t steps = 0;   ///< --steps for every run (0: the config's)
};

/// One run of the grid: its setting (everything but the seed) and its directory name.
struct SweepRun {
  std::string setting;  ///< e.g. "InvertedPendulum-koopman-ppo.max_grad_norm=5" (the --set parts sorted by key)
  std::string name;     ///< setting + "-s" + seed
  std::string env, policy;
  std::int64_t seed = 0;
  std::vector<std::string> sets;  ///< "key=value" for each axis
};

/// Splits "ppo.max_grad_norm=0.5,5" into an axis; commas inside brackets belong to a value ("[64,64],[32,32]").
SweepAxis parse_axis(const std::string& assignment);
/// "1-10", "1,3,5" or "4" (one seed) as a list; throws koop::Error on anything else.
std::vector<std::int64_t> parse_seeds(const std::string& text);
/// Reads a grid file: a [sweep] table (env, policy, seeds, config, steps) and a [set] table of key = value or
/// key = [values]; what the command line gave already wins over the file. A relative config path names a file
/// beside the grid file where one is there, else it is kept as written (a path from here, or a shipped name).
void apply_grid_file(SweepGrid& grid, const std::string& path);
/// Refuses, with one line, a grid that would mislead or escape: an env, policy, value or key given twice (a repeat
/// is no independent sample), text that is not UTF-8 or holds control characters, an empty key or name.
void check_grid(const SweepGrid& grid);
/// Every run, env-major then policy, axis values and seed; checks that the grid is not empty and that no two
/// settings share a directory. Names hold letters, digits and ._=+- only (never a separator or "..") and are at
/// most kMaxRunName bytes: a longer setting keeps its start and ends in a hash of the whole.
std::vector<SweepRun> expand(const SweepGrid& grid);
/// The longest run directory name expand() gives (a file name may have 255 bytes; logs add ".log").
inline constexpr std::size_t kMaxRunName = 200;
/// The first line of every sweep.toml grid_toml writes: how a sweep's own grid is told from a user's file.
inline constexpr const char* kGridTomlHeader =
    "# The grid of this sweep: koop sweep --grid this-file -o THIS_DIR resumes it.";
/// The grid as a TOML file that apply_grid_file reads back exactly, every string escaped; throws koop::Error
/// for text TOML cannot hold (not UTF-8).
std::string grid_toml(const SweepGrid& grid);

/// What one finished run reported in its summary.json.
struct SweepResult {
  const SweepRun* run = nullptr;
  bool done = false;  ///< trained to the end (not interrupted)
  double eval_mean = 0, eval_std = 0, wall_seconds = 0;
  bool diverged = false;  ///< ended early on a divergence (train.on_divergence = "stop")
  std::int64_t skipped_updates = 0, guard_events = 0, non_finite_events = 0;
};

/// Reads RUN_DIR/summary.json; done is false when it is missing or says the run was interrupted.
SweepResult read_result(const SweepRun& run, const std::string& run_dir);
/// The table over seeds: one row per setting with the final evaluation's mean +- std over seeds, and the runs
/// that diverged, the updates skipped and the guard events (all, and those that met a non-finite value).
std::string summary_table(const std::vector<SweepResult>& results);
/// One row per run: setting, seed, eval mean and std, wall seconds, and the counts above.
std::string summary_csv(const std::vector<SweepResult>& results);

}  // namespace koop::cli
