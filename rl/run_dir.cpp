#include "koop/rl/run_dir.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <utility>

#include <fmt/format.h>

#include "koop/core/atomic_file.hpp"
#include "koop/core/error.hpp"

namespace koop::rl {

namespace fs = std::filesystem;

namespace {

constexpr const char* kLockName = ".koop-lock";
constexpr const char* kWriteProbe = ".koop-write-test";

/// The pid written into the lock file by the process that holds it, or "" if unreadable.
std::string holder_pid(int fd) {
  char buf[32] = {};
  const ssize_t n = ::pread(fd, buf, sizeof buf - 1, 0);
  if (n <= 0) return "";
  std::string pid(buf, static_cast<std::size_t>(n));
  return pid.find_first_not_of("0123456789") == std::string::npos ? pid : "";
}

/// The first `n` bytes of `path` (fewer if it is shorter).
std::string head_of(const fs::path& path, std::size_t n) {
  std::ifstream in(path, std::ios::binary);
  std::string bytes(n, '\0');
  in.read(bytes.data(), static_cast<std::streamsize>(n));
  bytes.resize(static_cast<std::size_t>(std::max<std::streamsize>(in.gcount(), 0)));
  return bytes;
}

bool starts_with(const std::string& text, std::string_view prefix) {
  return text.size() >= prefix.size() && text.compare(0, prefix.size(), prefix) == 0;
}

bool metrics_has_rows(const fs::path& csv) {
  std::ifstream in(csv);
  std::string line;
  return std::getline(in, line) && std::getline(in, line) && !line.empty();
}

}  // namespace

RunDirLock::RunDirLock(const std::string& dir, const std::string& lock_name, const std::string& what) {
  const std::string path = (fs::path(dir) / lock_name).string();
  fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC | O_NOFOLLOW, 0644);
  if (fd_ < 0) throw Error(fmt::format("{}: cannot create the lock file ({})", dir, std::strerror(errno)));
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    const int err = errno;
    const std::string pid = holder_pid(fd_);
    ::close(fd_);
    fd_ = -1;
    if (err == EWOULDBLOCK)
      throw Error(fmt::format("{}: another {}{} is using this directory; wait for it to end or choose another", dir,
                              what, pid.empty() ? "" : fmt::format(" (pid {})", pid)));
    throw Error(fmt::format("{}: cannot lock the directory ({})", dir, std::strerror(err)));
  }
  const std::string pid = std::to_string(static_cast<long>(::getpid()));
  // The pid is only for the message a second run prints; a failure to record it does not matter.
  if (::ftruncate(fd_, 0) == 0) [[maybe_unused]] auto n = ::pwrite(fd_, pid.data(), pid.size(), 0);
}

RunDirLock::~RunDirLock() {
  if (fd_ >= 0) ::close(fd_);  // closing the last descriptor releases the lock
}

std::string file_koop_did_not_write(const std::string& dir) {
  const fs::path d(dir);
  // What each file koop writes begins with; a file koop is killed while creating is empty or a temporary name.
  const std::pair<const char*, std::string_view> signatures[] = {
      {"config.toml", kConfigTomlHeader},
      {"metrics.csv", "iteration,env_steps,"},
      {"summary.json", "{\n  \"iterations\": "},
      {"checkpoints/latest.koop", "KOOPARCH"},
      {"checkpoints/best.koop", "KOOPARCH"},
  };
  std::error_code ec;
  for (const auto& [name, signature] : signatures) {
    if (!fs::is_regular_file(d / name, ec) || fs::is_empty(d / name, ec)) continue;
    if (!starts_with(head_of(d / name, signature.size()), signature)) return name;
  }
  return "";
}

const std::vector<std::string>& run_artefacts() {
  static const std::vector<std::string> names = {"config.toml", "metrics.csv", "summary.json", kLockName,
                                                 kWriteProbe,   "checkpoints", "checkpoints/latest.koop",
                                                 "checkpoints/best.koop"};
  return names;
}

std::vector<std::string> run_results(const std::string& dir) {
  const fs::path d(dir);
  std::error_code ec;
  std::vector<std::string> out;
  if (fs::exists(d / "metrics.csv", ec) && metrics_has_rows(d / "metrics.csv")) out.push_back("metrics.csv");
  for (const char* f : {"summary.json", "checkpoints/latest.koop", "checkpoints/best.koop"})
    if (fs::exists(d / f, ec)) out.push_back(f);
  return out;
}

RunDirLock open_run_dir(const std::string& dir, const std::string& flag, bool resume, bool force) {
  const fs::path d(dir);
  std::error_code ec;
  const std::string where = fmt::format("{} {}", flag, dir);
  if (dir.empty()) throw Error(fmt::format("{}: the run directory is empty", flag));
  if (dir.front() == '-')
    throw Error(fmt::format("{} {}: the name begins with '-', as flags do (give ./{} to mean a directory)", flag,
                            dir, dir));
  const fs::path canonical = fs::weakly_canonical(fs::absolute(d, ec), ec);
  if (!ec && canonical == canonical.root_path())
    throw Error(fmt::format("{}: refusing to use the filesystem root as a run directory", where));

  const fs::file_status st = fs::status(d, ec);
  const bool exists = fs::exists(st);
  if (exists && !fs::is_directory(st)) throw Error(fmt::format("{}: exists and is not a directory", where));
  if (resume && !exists) throw Error(fmt::format("{}: no such directory", where));
  if (exists) {
    // A directory koop did not make: refuse it rather than mix a run into someone's files.
    bool any = false, ours = false;
    for (const fs::directory_entry& e : fs::directory_iterator(d, ec)) {
      any = true;
      const std::string name = e.path().filename().string();
      for (const std::string& a : run_artefacts())
        if (a.find('/') == std::string::npos && (name == a || is_atomic_temp_of(name, a))) ours = true;
    }
    if (ec) throw Error(fmt::format("{}: cannot read the directory ({})", where, ec.message()));
    if (any && !ours)
      throw Error(fmt::format("{}: holds files that are not a koop run; choose a new or empty directory", where));
    for (const std::string& a : run_artefacts()) {
      const fs::file_status s = fs::symlink_status(d / a, ec);
      if (!fs::exists(s)) continue;
      const bool ok = a == "checkpoints" ? fs::is_directory(s) : fs::is_regular_file(s);
      if (!ok)
        throw Error(fmt::format("{}: {} is not a regular {}", where, a, a == "checkpoints" ? "directory" : "file"));
    }
  } else {
    fs::create_directories(d, ec);
    if (ec) throw Error(fmt::format("{}: cannot create the directory ({})", where, ec.message()));
  }

  RunDirLock lock = [&] {
    try {
      return RunDirLock(dir);
    } catch (const Error& e) {
      throw Error(fmt::format("{} {}", flag, e.what()));
    }
  }();

  // Only now, with the directory ours, is what it holds stable enough to judge.
  if (const std::string foreign = file_koop_did_not_write(dir); !foreign.empty() && (resume || !force))
    throw Error(resume ? fmt::format("{}: {} was not written by koop, so this is no koop run to resume", where, foreign)
                       : fmt::format("{}: {} was not written by koop; move it away, or use --force to replace it",
                                     where, foreign));
  if (resume) {
    if (!fs::is_regular_file(d / "checkpoints" / "latest.koop", ec))
      throw Error(fmt::format("{}: no checkpoint there (checkpoints/latest.koop is missing)", where));
  } else if (!force) {
    const std::vector<std::string> results = run_results(dir);
    if (!results.empty())
      throw Error(fmt::format("{}: holds another run ({}); use --resume {} to continue it or --force to replace it",
                              where, results.front(), dir));
  }
  fs::create_directories(d / "checkpoints", ec);
  if (ec) throw Error(fmt::format("{}: cannot create {}/checkpoints ({})", where, dir, ec.message()));
  for (const fs::path& sub : {d, d / "checkpoints"})
    for (const fs::directory_entry& e : fs::directory_iterator(sub, ec)) {
      const std::string name = e.path().filename().string();
      for (const std::string& a : run_artefacts())
        if (is_atomic_temp_of(name, fs::path(a).filename().string())) fs::remove(e.path(), ec);
    }
  // An exclusive, unguessable name: a link planted at a fixed one would be written through.
  std::string probe = (d / kWriteProbe).string() + ".tmp.XXXXXX";
  const int fd = ::mkostemp(probe.data(), O_CLOEXEC);
  if (fd < 0) throw Error(fmt::format("{}: the directory is not writable ({})", where, std::strerror(errno)));
  ::close(fd);
  ::unlink(probe.c_str());
  return lock;
}

}  // namespace koop::rl
