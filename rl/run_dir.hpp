#pragma once
// A run directory owned by one `koop train` for the run's whole life: an exclusive OS lock on DIR/.koop-lock (the
// OS drops it when the process dies, however it dies), so two runs never write into one directory and --force
// never replaces a live run. Only a new or empty directory, or one that holds a koop run, is accepted.

#include <string>
#include <string_view>
#include <vector>

namespace koop::rl {

/// An exclusive flock on DIR/.koop-lock (a sweep's: DIR/.koop-sweep-lock), held while the object lives.
class RunDirLock {
 public:
  /// Locks the existing directory `dir` through its file `lock_name`; throws koop::Error naming the holder (`what`,
  /// e.g. "koop run") and its pid if another process holds it.
  explicit RunDirLock(const std::string& dir, const std::string& lock_name = ".koop-lock",
                      const std::string& what = "koop run");
  ~RunDirLock();
  RunDirLock(const RunDirLock&) = delete;
  RunDirLock& operator=(const RunDirLock&) = delete;
  RunDirLock(RunDirLock&& other) noexcept : fd_(other.fd_) { other.fd_ = -1; }
  RunDirLock& operator=(RunDirLock&&) = delete;

 private:
  int fd_ = -1;
};

/// The first line of every config.toml koop writes: how a run directory's config is told from a user's file.
inline constexpr std::string_view kConfigTomlHeader =
    "# The fully resolved configuration of this run: koop train --config this-file reproduces it.";

/// The first koop-named file in `dir` whose content koop did not write (a user's own metrics.csv or config.toml,
/// a summary.json or checkpoint that is something else), or "" if there is none.
std::string file_koop_did_not_write(const std::string& dir);

/// koop's files in a run directory, relative to it (what counts as "holds a run").
const std::vector<std::string>& run_artefacts();

/// The koop files in `dir` that are results — metric rows, a summary, a checkpoint — which only --force replaces.
std::vector<std::string> run_results(const std::string& dir);

/// Gets `dir` ready for a run and locks it: refuses the filesystem root, a non-directory, a directory of other
/// files, non-regular koop files, a koop-named file koop did not write (unless `force`), a live run, an existing run
/// without `resume` or `force`, and a resume without a checkpoint; creates the directory (never for a resume); removes temporary files left by a killed write.
/// Throws koop::Error, naming `flag` ("--out" or "--resume") and the directory, before writing anything.
RunDirLock open_run_dir(const std::string& dir, const std::string& flag, bool resume, bool force);

}  // namespace koop::rl
