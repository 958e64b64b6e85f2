#pragma once
// A run directory owned by one `koop train` for the run's whole life: an exclusive OS lock on DIR/.koop-lock (the
// OS drops it when the process dies, however it dies), so two runs never write into one directory and --force
// never replaces a live run. Only a new or empty directory, or one that holds a koop run, is accepted.

#include <string>
#include <vector>

namespace koop::rl {

/// An exclusive flock on DIR/.koop-lock, held while the object lives.
class RunDirLock {
 public:
  /// Locks the existing directory `dir`; throws koop::Error naming the holder's pid if another process holds it.
  explicit RunDirLock(const std::string& dir);
  ~RunDirLock();
  RunDirLock(const RunDirLock&) = delete;
  RunDirLock& operator=(const RunDirLock&) = delete;
  RunDirLock(RunDirLock&& other) noexcept : fd_(other.fd_) { other.fd_ = -1; }
  RunDirLock& operator=(RunDirLock&&) = delete;

 private:
  int fd_ = -1;
};

/// koop's files in a run directory, relative to it (what counts as "holds a run").
const std::vector<std::string>& run_artefacts();

/// The koop files in `dir` that are results — metric rows, a summary, a checkpoint — which only --force replaces.
std::vector<std::string> run_results(const std::string& dir);

/// Gets `dir` ready for a run and locks it: refuses the filesystem root, a non-directory, a directory of other
/// files, non-regular koop files, a live run, an existing run without `resume` or `force`, and a resume without a
/// checkpoint; creates the directory (never for a resume); removes temporary files left by a killed write.
/// Throws koop::Error, naming `flag` ("--out" or "--resume") and the directory, before writing anything.
RunDirLock open_run_dir(const std::string& dir, const std::string& flag, bool resume, bool force);

}  // namespace koop::rl
