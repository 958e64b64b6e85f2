// `koop sweep`: a grid of `koop train` runs, N at a time as separate processes, each in SWEEP_DIR/runs/NAME with
// its output in SWEEP_DIR/logs/NAME.log. A finished run is skipped and an interrupted one resumed, so the same
// command continues a sweep. Under `mpirun -np R`, rank r takes runs r, r + R, ... of the grid and rank 0 prints
// the table once every rank is done.

#include <fcntl.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <sstream>
#include <string_view>
#include <thread>

#include <fmt/format.h>

#ifdef KOOP_HAVE_MPI
#include <mpi.h>
#endif

#include "koop/core/atomic_file.hpp"
#include "koop/core/error.hpp"
#include "koop/rl/config.hpp"
#include "koop/rl/run_dir.hpp"
#include "tools/koop/commands.hpp"
#include "tools/koop/flags.hpp"
#include "tools/koop/format.hpp"
#include "tools/koop/sweep_grid.hpp"
#include "tools/koop/train_request.hpp"

extern char** environ;

namespace fs = std::filesystem;

namespace koop::cli {

namespace {

struct SweepArgs {
  SweepGrid grid;
  std::string grid_file, out, seeds;
  std::vector<std::string> sets;
  int jobs = 0, threads = 1;
  bool dry_run = false, report = false;
};

volatile std::sig_atomic_t g_stop_signal = 0;
extern "C" void on_sweep_stop_signal(int sig) { g_stop_signal = sig; }

/// This process's share of the grid: rank and size under mpirun, else 0 of 1.
class Ranks {
 public:
  Ranks() {
#ifdef KOOP_HAVE_MPI
    if (std::getenv("OMPI_COMM_WORLD_SIZE") || std::getenv("PMI_SIZE")) {
      MPI_Init(nullptr, nullptr);
      MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
      MPI_Comm_size(MPI_COMM_WORLD, &size_);
      mpi_ = true;
    }
#else
    if (const char* s = std::getenv("OMPI_COMM_WORLD_SIZE"); s && std::atoi(s) > 1)
      throw Error("sweep: started under mpirun, but this koop was built without MPI (install libopenmpi-dev and "
                  "rebuild); run one koop sweep per machine instead");
#endif
  }
  ~Ranks() {
#ifdef KOOP_HAVE_MPI
    if (mpi_) MPI_Finalize();
#endif
  }
  Ranks(const Ranks&) = delete;
  Ranks& operator=(const Ranks&) = delete;
  /// Whether `ok` holds on every rank (waits until every rank got here).
  bool all(bool ok) {
#ifdef KOOP_HAVE_MPI
    if (mpi_) {
      int mine = ok ? 1 : 0, every = 0;
      MPI_Allreduce(&mine, &every, 1, MPI_INT, MPI_MIN, MPI_COMM_WORLD);
      return every == 1;
    }
#endif
    return ok;
  }
  /// Waits until every rank got here.
  void barrier() {
#ifdef KOOP_HAVE_MPI
    if (mpi_) MPI_Barrier(MPI_COMM_WORLD);
#endif
  }
  int rank() const { return rank_; }
  int size() const { return size_; }

 private:
  int rank_ = 0, size_ = 1;
  [[maybe_unused]] bool mpi_ = false;
};

/// The argument list of the `koop train` that starts or continues a run.
std::vector<std::string> train_argv(const SweepArgs& a, const SweepRun& r, const fs::path& dir) {
  const std::string self = fs::read_symlink("/proc/self/exe").string();
  std::error_code ec;
  if (fs::exists(dir / "checkpoints" / "latest.koop", ec))
    return {self, "train", "--resume", dir.string(), "--threads", std::to_string(a.threads), "--quiet"};
  std::vector<std::string> argv = {self, "train", "--env", r.env, "--policy", r.policy, "--seed",
                                   std::to_string(r.seed), "--threads", std::to_string(a.threads), "--out",
                                   dir.string(), "--quiet"};
  if (!a.grid.config.empty()) argv.insert(argv.end(), {"--config", a.grid.config});
  if (a.grid.steps > 0) argv.insert(argv.end(), {"--steps", std::to_string(a.grid.steps)});
  for (const std::string& s : r.sets) argv.insert(argv.end(), {"--set", s});
  if (fs::exists(dir, ec)) argv.push_back("--force");  // a start that died before its first checkpoint
  return argv;
}

/// Starts argv with stdout and stderr appended to `log` and stdin from /dev/null; returns the child's pid. The child
/// gets a process group of its own, so that only the sweep signals it (a terminal's Ctrl-C reaches the sweep, which
/// passes one SIGINT on: two would abort the run unsaved), and SIGTERM, which koop train answers by saving a
/// checkpoint, when the sweep dies, however it dies.
pid_t spawn(const std::vector<std::string>& argv, const fs::path& log) {
  std::vector<char*> args;
  for (const std::string& s : argv) args.push_back(const_cast<char*>(s.c_str()));
  args.push_back(nullptr);
  const int out = ::open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC | O_NOFOLLOW, 0644);
  if (out < 0) throw Error(fmt::format("sweep: cannot write {}: {}", log.string(), std::strerror(errno)));
  const int in = ::open("/dev/null", O_RDONLY | O_CLOEXEC);
  if (in < 0) {
    ::close(out);
    throw Error(fmt::format("sweep: cannot open /dev/null: {}", std::strerror(errno)));
  }
  const pid_t parent = ::getpid();
  const pid_t pid = ::fork();
  if (pid == 0) {
    // The child: only async-signal-safe calls until exec. A sweep that died before prctl took effect is noticed
    // by the parent pid having changed. The descriptors move above 2 first (close-on-exec), so that dup2 onto
    // 0, 1 and 2 always makes fresh ones that stay open across exec.
    const int hi_in = ::fcntl(in, F_DUPFD_CLOEXEC, 10), hi_out = ::fcntl(out, F_DUPFD_CLOEXEC, 10);
    if (::setpgid(0, 0) != 0 || ::prctl(PR_SET_PDEATHSIG, SIGTERM) != 0 || ::getppid() != parent || hi_in < 0 ||
        hi_out < 0 || ::dup2(hi_in, STDIN_FILENO) < 0 || ::dup2(hi_out, STDOUT_FILENO) < 0 ||
        ::dup2(hi_out, STDERR_FILENO) < 0)
      ::_exit(127);
    ::execve(args[0], args.data(), environ);
    constexpr char kExecFailed[] = "koop sweep: could not start koop train (exec failed)\n";
    [[maybe_unused]] const ssize_t n = ::write(STDERR_FILENO, kExecFailed, sizeof kExecFailed - 1);
    ::_exit(127);
  }
  const int err = errno;
  ::close(in);
  ::close(out);
  if (pid < 0) throw Error(fmt::format("sweep: cannot start {}: {}", args[0], std::strerror(err)));
  ::setpgid(pid, pid);  // also here, so that a signal right after fork() already finds the group (EACCES after exec)
  return pid;
}

/// The last non-empty line of a log, for a failed run's message.
std::string last_line(const fs::path& log) {
  std::ifstream f(log);
  std::string line, last;
  while (std::getline(f, line))
    if (!line.empty()) last = line;
  return last;
}

/// How a child that did not succeed ended, for its line: the signal that killed it, a start that failed, else its
/// log's last line.
std::string failure_of(int status, const fs::path& log) {
  if (WIFSIGNALED(status))
    return fmt::format("killed by signal {} ({})", WTERMSIG(status), ::strsignal(WTERMSIG(status)));
  if (WIFEXITED(status) && WEXITSTATUS(status) == 127) return "could not start koop train (exit 127)";
  return last_line(log);
}

std::string eval_text(const SweepResult& r) {
  return std::isfinite(r.eval_mean) ? fmt::format("eval {:.1f} ± {:.1f}", r.eval_mean, r.eval_std) : "no eval";
}

/// The name of a sweep's copy of its --config file, in the sweep directory (sweep.toml names it from beside itself).
constexpr const char* kConfigCopy = "config.toml";

/// A whole file's text; throws koop::Error naming it if it cannot be read.
std::string read_text_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  if (!f) throw Error(fmt::format("sweep: cannot read {}", path));
  return ss.str();
}

/// A --config that names a file is copied into the sweep as config.toml and every run reads the copy, so runs
/// started later, or from another directory or machine, get the settings the sweep started with. A shipped name
/// (paper/X.toml) resolves anywhere and is kept as it is, unless the sweep already holds a copy: then only that
/// same file is accepted. Returns the --config to give the runs. With `write` false, only checks (nothing is written)
/// and returns `config`.
std::string keep_config_copy(const fs::path& root, const std::string& config, bool write) {
  std::error_code ec;
  const fs::path copy = root / kConfigCopy;
  const bool have_copy = fs::exists(copy, ec);
  if (config.empty()) return config;
  if (!fs::is_regular_file(config, ec)) {
    if (have_copy)
      throw Error(fmt::format("sweep: {} started with the config file it keeps as {}; --config {} is not a file "
                              "here (give that file, or leave --config out to continue with the copy)",
                              root.string(), copy.string(), config));
    return config;
  }
  if (have_copy && fs::equivalent(copy, config, ec)) return copy.string();
  const std::string text = read_text_file(config);
  rl::TrainConfig probe;
  rl::apply_toml(probe, text, config);  // a malformed config fails here, once, not in every run
  if (have_copy && read_text_file(copy.string()) != text)
    throw Error(fmt::format("sweep: --config {} differs from the config {} started with ({}); start a new sweep "
                            "directory for new settings",
                            config, root.string(), copy.string()));
  if (!write) return config;
  write_file_atomically(copy.string(), text);
  return copy.string();
}

/// What a sweep writes in its directory: anything else there, with none of these, is someone's files.
constexpr const char* kSweepFiles[] = {"sweep.toml", kConfigCopy, "runs", "logs", "summary.md", "summary.csv",
                                       ".koop-sweep-lock"};

/// Refuses an -o that is not a directory, a directory of files that are not a sweep (as koop train --out refuses
/// one), and a sweep.toml that koop sweep did not write.
void check_sweep_dir(const fs::path& root, const std::string& out) {
  std::error_code ec;
  const fs::file_status st = fs::status(root, ec);
  if (!fs::exists(st)) return;
  if (!fs::is_directory(st)) throw Error(fmt::format("sweep: -o {} exists and is not a directory", out));
  bool any = false, ours = false;
  for (const fs::directory_entry& e : fs::directory_iterator(root, ec)) {
    any = true;
    const std::string name = e.path().filename().string();
    for (const char* known : kSweepFiles) ours = ours || name == known || is_atomic_temp_of(name, known);
  }
  if (ec) throw Error(fmt::format("sweep: cannot read -o {} ({})", out, ec.message()));
  if (any && !ours)
    throw Error(fmt::format("sweep: -o {} holds files that are not a koop sweep; choose a new or empty directory", out));
  // The sweep's own files are plain files and directories: a link planted in their place would be written through.
  for (const char* known : kSweepFiles) {
    const fs::file_status s = fs::symlink_status(root / known, ec);
    if (!fs::exists(s)) continue;
    const bool folder = std::string_view(known) == "runs" || std::string_view(known) == "logs";
    if (folder ? !fs::is_directory(s) : !fs::is_regular_file(s))
      throw Error(fmt::format("sweep: -o {}: {} is not a regular {}", out, known, folder ? "directory" : "file"));
  }
  const fs::path stored = root / "sweep.toml";
  if (!fs::exists(fs::symlink_status(stored, ec))) return;
  std::string first;
  if (fs::is_regular_file(fs::symlink_status(stored, ec))) {
    std::ifstream in(stored);
    std::getline(in, first);
  }
  if (first != kGridTomlHeader)
    throw Error(fmt::format("sweep: {} was not written by koop sweep; move it away or choose another -o",
                            stored.string()));
}

/// A sweep continued from a command line must give its runs the steps it gave them before: runs resumed to another
/// total would be reported beside runs they do not match.
void check_same_steps(const fs::path& stored, const SweepGrid& grid, const std::string& out) {
  SweepGrid before;
  apply_grid_file(before, stored.string());
  if (before.steps == grid.steps) return;
  auto said = [](std::int64_t steps) { return steps > 0 ? fmt::format("--steps {}", steps) : "the config's steps"; };
  throw Error(fmt::format("sweep: {} was started with {} and this command gives {}: its runs would not match; give "
                          "{} again, or start a new sweep directory",
                          out, said(before.steps), said(grid.steps), said(before.steps)));
}

/// Builds each setting's configuration as its `koop train` will, so that an unknown env, policy or key, a value out
/// of range or a bad config file is one line before anything is written or started.
void check_runs(const SweepArgs& a, const std::vector<SweepRun>& runs) {
  std::set<std::string> checked;
  for (const SweepRun& r : runs) {
    if (!checked.insert(r.setting).second) continue;
    TrainRequest request;
    request.env = r.env;
    request.policy = r.policy;
    request.config = a.grid.config;
    request.sets = r.sets;
    request.steps = a.grid.steps > 0 ? a.grid.steps : -1;
    request.seed = *std::max_element(a.grid.seeds.begin(), a.grid.seeds.end());
    request.threads = a.threads;
    try {
      train_config(request);
    } catch (const Error& e) {
      std::string why = e.what();
      if (why.rfind("train: ", 0) == 0) why = why.substr(7);
      throw Error(fmt::format("sweep: {}: {}", r.setting, why));
    }
  }
}

int sweep(SweepArgs& a) {
  for (const std::string& s : a.sets) a.grid.axes.push_back(parse_axis(s));
  if (!a.seeds.empty()) a.grid.seeds = parse_seeds(a.seeds);
  const fs::path root(a.out);
  std::error_code ec;
  const fs::path stored = root / "sweep.toml";
  if (a.out.empty() || a.out.front() == '-')
    throw Error(fmt::format("sweep: -o '{}': a sweep directory needs a name that does not begin with '-'", a.out));
  check_sweep_dir(root, a.out);
  const bool continued =
      a.grid_file.empty() && a.grid.envs.empty() && a.grid.policies.empty() && fs::exists(stored, ec);
  if (!a.grid_file.empty()) apply_grid_file(a.grid, a.grid_file);
  else if (continued) {
    apply_grid_file(a.grid, stored.string());  // `koop sweep -o DIR` alone continues DIR's grid
    if (a.grid.config == kConfigCopy)          // the sweep's own copy, which apply_grid_file did not find
      throw Error(fmt::format("sweep: {} names its config copy {}, which is missing", a.out, kConfigCopy));
  }
  if (a.grid.seeds.empty()) a.grid.seeds = {1};
  check_grid(a.grid);
  const std::vector<SweepRun> runs = expand(a.grid);
  keep_config_copy(root, a.grid.config, false);
  check_runs(a, runs);
  if (fs::exists(stored, ec)) check_same_steps(stored, a.grid, a.out);
  auto run_dir = [&](const SweepRun& r) { return root / "runs" / r.name; };
  auto log_of = [&](const SweepRun& r) { return root / "logs" / (r.name + ".log"); };

  if (a.dry_run) {
    for (const SweepRun& r : runs) {
      std::string line;
      for (const std::string& s : train_argv(a, r, run_dir(r))) line += (line.empty() ? "" : " ") + s;
      std::cout << line << "\n";
    }
    return 0;
  }
  auto results = [&] {
    std::vector<SweepResult> out;
    for (const SweepRun& r : runs) out.push_back(read_result(r, run_dir(r).string()));
    return out;
  };
  auto write_summary = [&](const std::vector<SweepResult>& res) {
    const std::string table = summary_table(res);
    write_file_atomically((root / "summary.md").string(), table);
    write_file_atomically((root / "summary.csv").string(), summary_csv(res));
    std::cout << table << std::flush;
  };
  if (a.report) {
    if (!fs::exists(stored, ec)) throw Error(fmt::format("sweep: {} holds no sweep (no sweep.toml)", a.out));
    write_summary(results());
    return 0;
  }

  Ranks ranks;
  fs::create_directories(root / "runs", ec);
  fs::create_directories(root / "logs", ec);
  if (ec) throw Error(fmt::format("sweep: cannot create {} ({})", a.out, ec.message()));
  // Rank 0 keeps the copy; the others, which may not see the original file, read it once it is there.
  std::string config_error;
  std::optional<rl::RunDirLock> lock;  // one sweep at a time in a directory (rank 0 holds it for all ranks)
  if (ranks.rank() == 0) {
    try {
      try {
        lock.emplace(root.string(), ".koop-sweep-lock", "koop sweep");
      } catch (const Error& e) {
        throw Error(fmt::format("sweep: {}", e.what()));
      }
      a.grid.config = keep_config_copy(root, a.grid.config, true);
    } catch (const Error& e) {
      config_error = e.what();
    }
  }
  if (!ranks.all(config_error.empty()))
    throw Error(ranks.rank() == 0 ? config_error : "sweep: rank 0 could not set up the sweep's config");
  const std::string copy = (root / kConfigCopy).string();
  if (ranks.rank() != 0 && !a.grid.config.empty() && fs::exists(copy, ec)) a.grid.config = copy;
  if (ranks.rank() == 0) {
    SweepGrid as_stored = a.grid;  // sweep.toml names the copy from beside itself
    if (as_stored.config == copy) as_stored.config = kConfigCopy;
    write_file_atomically(stored.string(), grid_toml(as_stored));
  }

  std::vector<const SweepRun*> todo;
  int skipped = 0;
  for (std::size_t i = 0; i < runs.size(); ++i) {
    if (static_cast<int>(i % static_cast<std::size_t>(ranks.size())) != ranks.rank()) continue;
    if (read_result(runs[i], run_dir(runs[i]).string()).done) ++skipped;
    else todo.push_back(&runs[i]);
  }
  const int jobs = a.jobs > 0 ? a.jobs : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  const std::string who = ranks.size() > 1 ? fmt::format("sweep rank {}/{}", ranks.rank(), ranks.size()) : "sweep";
  std::cout << fmt::format("{}: {} runs, {} already done, {} to run, {} at a time -> {}\n", who,
                           todo.size() + static_cast<std::size_t>(skipped), skipped, todo.size(), jobs, a.out)
            << std::flush;

  struct sigaction sa {};
  sa.sa_handler = on_sweep_stop_signal;
  sigemptyset(&sa.sa_mask);
  for (int sig : {SIGINT, SIGTERM, SIGHUP}) sigaction(sig, &sa, nullptr);

  using Clock = std::chrono::steady_clock;
  std::map<pid_t, std::pair<const SweepRun*, Clock::time_point>> running;
  std::size_t next = 0, finished = 0;
  int failed = 0;
  double busy_seconds = 0;
  bool forwarded = false;
  while (next < todo.size() || !running.empty()) {
    while (!g_stop_signal && next < todo.size() && static_cast<int>(running.size()) < jobs) {
      const SweepRun& r = *todo[next++];
      running[spawn(train_argv(a, r, run_dir(r)), log_of(r))] = {&r, Clock::now()};
    }
    if (g_stop_signal && !forwarded) {
      // koop train saves a checkpoint on SIGINT; the sweep waits for every run to stop and can be resumed.
      for (const auto& [pid, run] : running) ::kill(pid, SIGINT);
      forwarded = true;
      std::cout << fmt::format("{}: stopping {} runs after their checkpoints\n", who, running.size()) << std::flush;
    }
    if (running.empty()) break;
    // Polled, not blocking: a signal that comes between the check above and a blocking wait would otherwise go
    // unforwarded until some run ends on its own.
    int status = 0;
    const pid_t pid = ::waitpid(-1, &status, WNOHANG);
    if (pid <= 0) {
      if (pid < 0 && errno == ECHILD) break;
      ::usleep(100000);
      continue;
    }
    const auto it = running.find(pid);
    if (it == running.end()) continue;
    const SweepRun& r = *it->second.first;
    const double seconds = std::chrono::duration<double>(Clock::now() - it->second.second).count();
    running.erase(it);
    ++finished;
    busy_seconds += seconds;
    const SweepResult res = read_result(r, run_dir(r).string());
    const bool ok = WIFEXITED(status) && WEXITSTATUS(status) == 0 && res.done;
    if (!ok && !g_stop_signal) ++failed;
    const std::size_t left = todo.size() - next;
    const double eta = busy_seconds / static_cast<double>(finished) * static_cast<double>(left + running.size()) / jobs;
    std::string what = ok ? eval_text(res)
                          : g_stop_signal ? "stopped (resume with the same command)"
                                          : fmt::format("FAILED: {} (log {})", failure_of(status, log_of(r)),
                                                        log_of(r).string());
    std::cout << fmt::format("[{}/{}] {}  {}  ({})  | {} running, {} to start, eta {}\n", finished, todo.size(),
                             r.name, what, duration(seconds), running.size(), left, duration(eta))
              << std::flush;
  }
  ranks.barrier();
  if (ranks.rank() == 0) write_summary(results());
  if (g_stop_signal) return 128 + g_stop_signal;
  if (failed) {
    std::cerr << fmt::format("koop: sweep: {} of {} runs failed; their logs are in {}\n", failed, todo.size(),
                             (root / "logs").string());
    return 1;
  }
  return 0;
}

}  // namespace

void add_sweep(CLI::App& app, Runner& run) {
  auto a = std::make_shared<SweepArgs>();
#ifdef KOOP_HAVE_MPI
  const char* mpi = "spread over machines under mpirun";
#else
  const char* mpi = "built without MPI, so one machine only";
#endif
  CLI::App* sub = app.add_subcommand(
      "sweep", fmt::format("run a grid of training runs (env x policy x --set x seed), N at a time, resumable; {}", mpi));
  sub->add_option("-o,--out", a->out, "sweep directory (runs/, logs/, sweep.toml, summary.md)")->required();
  sub->add_option("--grid", a->grid_file, "TOML grid: [sweep] env, policy, seeds, config, steps; [set] key = [values]");
  sub->add_option("--env", a->grid.envs, "environments")->delimiter(',');
  sub->add_option("--policy", a->grid.policies, "policy kinds (mlp, koopman, koopman-residual)")->delimiter(',');
  sub->add_option("--seeds", a->seeds, "seeds: 1-10, 1,3,5 or 4 (default 1)");
  sub->add_option("--set", a->sets, "key=value1,value2,...: one axis of the grid (repeatable)");
  sub->add_option("--config", a->grid.config, "--config for every run");
  add_number(sub, "--steps", a->grid.steps, 1, "--steps for every run");
  add_number(sub, "-j,--jobs", a->jobs, {1, 4096}, "runs at a time on this machine (default: one per core)");
  add_number(sub, "--threads", a->threads, {1, 4096}, "env threads of each run (default 1)");
  sub->add_flag("--dry-run", a->dry_run, "print each run's koop train command and exit");
  sub->add_flag("--report", a->report, "print the table of what has finished and exit");
  sub->callback([a, &run] { run = [a] { return sweep(*a); }; });
}

}  // namespace koop::cli
