#include "koop/core/atomic_file.hpp"

#include <doctest/doctest.h>
#include <fcntl.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <csignal>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>

#include "koop/core/error.hpp"

using namespace koop;
namespace fs = std::filesystem;

namespace {

struct TempDir {
  TempDir() {
    std::string pattern = (fs::temp_directory_path() / "koop-atomic-XXXXXX").string();
    path = ::mkdtemp(pattern.data());
  }
  ~TempDir() { fs::remove_all(path); }
  std::string file(const std::string& name) const { return (path / name).string(); }
  /// The names in the directory, sorted.
  std::set<std::string> names() const {
    std::set<std::string> out;
    for (const auto& e : fs::directory_iterator(path)) out.insert(e.path().filename().string());
    return out;
  }
  fs::path path;
};

std::string read(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), {});
}

mode_t mode_of(const std::string& path) {
  struct stat st {};
  REQUIRE(::lstat(path.c_str(), &st) == 0);
  return st.st_mode;
}

/// While alive, writes past `bytes` fail with EFBIG (the signal that would kill the process is ignored).
struct FileSizeLimit {
  explicit FileSizeLimit(rlim_t bytes) {
    ::getrlimit(RLIMIT_FSIZE, &saved);
    old_handler = std::signal(SIGXFSZ, SIG_IGN);
    rlimit limit = saved;
    limit.rlim_cur = bytes;
    ::setrlimit(RLIMIT_FSIZE, &limit);
  }
  ~FileSizeLimit() {
    ::setrlimit(RLIMIT_FSIZE, &saved);
    std::signal(SIGXFSZ, old_handler);
  }
  rlimit saved{};
  void (*old_handler)(int) = nullptr;
};

}  // namespace

TEST_CASE("a write appears whole under its name and leaves nothing else behind") {
  TempDir dir;
  write_file_atomically(dir.file("out.json"), "[1]\n");
  CHECK(read(dir.file("out.json")) == "[1]\n");
  write_file_atomically(dir.file("out.json"), "[2]\n");
  CHECK(read(dir.file("out.json")) == "[2]\n");
  CHECK(dir.names() == std::set<std::string>{"out.json"});
}

TEST_CASE("a replaced file keeps its permissions; a new one gets the umask's") {
  TempDir dir;
  write_file_atomically(dir.file("kept"), "a");
  ::chmod(dir.file("kept").c_str(), 0640);
  write_file_atomically(dir.file("kept"), "b");
  CHECK((mode_of(dir.file("kept")) & 07777) == 0640);
  const mode_t mask = ::umask(022);
  write_file_atomically(dir.file("new"), "c");
  ::umask(mask);
  CHECK((mode_of(dir.file("new")) & 07777) == 0644);
}

TEST_CASE("a failed write leaves the previous file as it was and no temporary file") {
  TempDir dir;
  const std::string path = dir.file("ckpt.koop");
  write_file_atomically(path, "previous");
  {
    FileSizeLimit limit(4096);
    CHECK_THROWS_WITH_AS(write_file_atomically(path, std::string(100000, 'x')),
                         doctest::Contains(("cannot write " + path).c_str()), Error);
  }
  CHECK(read(path) == "previous");
  CHECK(dir.names() == std::set<std::string>{"ckpt.koop"});
  {
    AtomicFile abandoned(path);  // destroyed without commit(): as if the writer threw
    std::fputs("half", abandoned.stream());
  }
  CHECK(read(path) == "previous");
  CHECK(dir.names() == std::set<std::string>{"ckpt.koop"});
  CHECK_THROWS_AS(write_file_atomically(dir.file("no/such/dir/x"), "x"), Error);
}

TEST_CASE("the temporary file is created exclusively under a name another process cannot predict") {
  TempDir dir;
  const std::string path = dir.file("summary.json"), victim = dir.file("victim");
  write_file_atomically(victim, "keep me");
  // A link planted at every name a pid-based scheme could use: none of them is written through.
  fs::create_symlink(victim, path + ".tmp." + std::to_string(::getpid()));
  fs::create_symlink(victim, path + ".tmp");
  AtomicFile out(path);
  CHECK(out.temp_path().rfind(path + ".tmp.", 0) == 0);
  CHECK(S_ISREG(mode_of(out.temp_path())));
  CHECK(fs::path(out.temp_path()).parent_path() == dir.path);
  CHECK(is_atomic_temp_of(fs::path(out.temp_path()).filename().string(), "summary.json"));
  std::fputs("{}", out.stream());
  out.commit();
  CHECK(read(victim) == "keep me");
  CHECK(read(path) == "{}");
  AtomicFile a(path), b(path);
  CHECK(a.temp_path() != b.temp_path());
}

TEST_CASE("a symbolic link is followed: its target is replaced and the link survives") {
  TempDir dir;
  fs::create_directory(dir.path / "real");
  write_file_atomically(dir.file("real/metrics.json"), "old");
  fs::create_symlink("real/metrics.json", dir.path / "link.json");       // relative
  fs::create_symlink(dir.path / "link.json", dir.path / "chain.json");  // a link to a link
  write_file_atomically(dir.file("chain.json"), "new");
  CHECK(S_ISLNK(mode_of(dir.file("chain.json"))));
  CHECK(S_ISLNK(mode_of(dir.file("link.json"))));
  CHECK(read(dir.file("real/metrics.json")) == "new");
  CHECK(dir.names() == std::set<std::string>{"chain.json", "link.json", "real"});

  fs::create_symlink("real/fresh.json", dir.path / "dangling.json");  // the target does not exist yet
  write_file_atomically(dir.file("dangling.json"), "made");
  CHECK(S_ISLNK(mode_of(dir.file("dangling.json"))));
  CHECK(read(dir.file("real/fresh.json")) == "made");

  fs::create_symlink("loop-b", dir.path / "loop-a");
  fs::create_symlink("loop-a", dir.path / "loop-b");
  CHECK_THROWS_WITH_AS(write_file_atomically(dir.file("loop-a"), "x"), doctest::Contains("symbolic links"), Error);
}

TEST_CASE("a FIFO is written through, not replaced") {
  TempDir dir;
  const std::string fifo = dir.file("pipe");
  REQUIRE(::mkfifo(fifo.c_str(), 0600) == 0);
  // A reader opened first, without blocking: the write finds it, and a write that replaced the FIFO instead would
  // leave it empty rather than hang the test.
  const int reader = ::open(fifo.c_str(), O_RDONLY | O_NONBLOCK);
  REQUIRE(reader >= 0);
  write_file_atomically(fifo, "through the pipe\n");
  char buf[64] = {};
  const ssize_t n = ::read(reader, buf, sizeof buf);
  ::close(reader);
  CHECK(std::string(buf, static_cast<std::size_t>(std::max<ssize_t>(n, 0))) == "through the pipe\n");
  CHECK(S_ISFIFO(mode_of(fifo)));
  CHECK(dir.names() == std::set<std::string>{"pipe"});
}

TEST_CASE("a character device is written through, not replaced") {
  // Private nodes of the null and full devices, so that a regression replaces a file of the test's, not /dev/null.
  TempDir dir;
  const std::string null = dir.file("null"), full = dir.file("full");
  const auto usable = [](const std::string& node) {
    const int fd = ::open(node.c_str(), O_WRONLY);  // fails on a nodev filesystem even for root
    if (fd >= 0) ::close(fd);
    return fd >= 0;
  };
  if (::mknod(null.c_str(), S_IFCHR | 0666, ::makedev(1, 3)) != 0 ||
      ::mknod(full.c_str(), S_IFCHR | 0666, ::makedev(1, 7)) != 0 || !usable(null) || !usable(full)) {
    MESSAGE("no usable device nodes here (mknod needs root and a filesystem that allows devices): skipped");
    return;
  }
  write_file_atomically(null, "discarded");
  CHECK(S_ISCHR(mode_of(null)));
  // A full device fails the write with its own error, and stays a device.
  CHECK_THROWS_WITH_AS(write_file_atomically(full, std::string(1 << 16, 'x')),
                       doctest::Contains(("cannot write " + full + ": No space left").c_str()), Error);
  CHECK(S_ISCHR(mode_of(full)));
  CHECK(dir.names() == std::set<std::string>{"full", "null"});
}

TEST_CASE("/dev/stdout and /dev/fd/N write to this process's own descriptor") {
  int fds[2];
  REQUIRE(::pipe(fds) == 0);
  const int target = ::fcntl(fds[1], F_DUPFD, 40);
  REQUIRE(target >= 40);
  write_file_atomically("/dev/fd/" + std::to_string(target), "to fd\n");
  write_file_atomically("/proc/self/fd/" + std::to_string(target), "again\n");
  ::close(target);
  ::close(fds[1]);
  char buf[64] = {};
  const ssize_t n = ::read(fds[0], buf, sizeof buf);
  ::close(fds[0]);
  CHECK(std::string(buf, static_cast<std::size_t>(std::max<ssize_t>(n, 0))) == "to fd\nagain\n");
  CHECK_THROWS_WITH_AS(write_file_atomically("/dev/fd/987654", "x"), doctest::Contains("cannot write /dev/fd/987654"),
                       Error);
}

TEST_CASE("a directory, a socket and an empty name are refused with one line") {
  TempDir dir;
  CHECK_THROWS_WITH_AS(write_file_atomically(dir.path.string(), "x"), doctest::Contains("it is a directory"), Error);
  const std::string sock = dir.file("sock");
  const int fd = ::socket(AF_UNIX, SOCK_STREAM, 0);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::strncpy(addr.sun_path, sock.c_str(), sizeof addr.sun_path - 1);
  REQUIRE(::bind(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) == 0);
  CHECK_THROWS_WITH_AS(write_file_atomically(sock, "x"), doctest::Contains("it is a socket"), Error);
  ::close(fd);
  CHECK(S_ISSOCK(mode_of(sock)));
  CHECK_THROWS_WITH_AS(write_file_atomically("", "x"), doctest::Contains("empty name"), Error);
}

TEST_CASE("the temporary names of a write are recognised, and nothing else is") {
  CHECK(is_atomic_temp_of("metrics.csv.tmp.a1B2c3", "metrics.csv"));
  CHECK(is_atomic_temp_of("metrics.csv.tmp.4242", "metrics.csv"));  // what older koop versions left
  CHECK_FALSE(is_atomic_temp_of("metrics.csv.tmp.", "metrics.csv"));
  CHECK_FALSE(is_atomic_temp_of("metrics.csv.tmp.a/b", "metrics.csv"));
  CHECK_FALSE(is_atomic_temp_of("metrics.csv.bak", "metrics.csv"));
  CHECK_FALSE(is_atomic_temp_of("notes.csv.tmp.123", "metrics.csv"));
}

TEST_CASE("a directory of frames behind a symbolic link is filled through it") {
  TempDir dir;
  fs::create_directory(dir.path / "frames-real");
  fs::create_directory_symlink("frames-real", dir.path / "frames");
  {
    AtomicDir out(dir.file("frames/"));
    write_file_atomically(out.temp_path() + "/frame_00000.png", "png");
    out.commit();
  }
  CHECK(S_ISLNK(mode_of(dir.file("frames"))));
  CHECK(read(dir.file("frames-real/frame_00000.png")) == "png");
  CHECK(dir.names() == std::set<std::string>{"frames", "frames-real"});
}

TEST_CASE("check_writable says in advance what a write would say, and leaves nothing") {
  TempDir dir;
  CHECK_NOTHROW(check_writable(dir.file("new.json")));
  write_file_atomically(dir.file("old.json"), "x");
  CHECK_NOTHROW(check_writable(dir.file("old.json")));
  const std::string fifo = dir.file("pipe");
  REQUIRE(::mkfifo(fifo.c_str(), 0600) == 0);
  CHECK_NOTHROW(check_writable(fifo));  // returns at once: no reader is waited for
  CHECK_THROWS_WITH_AS(check_writable(dir.file("no/such/dir/x")), doctest::Contains("No such file"), Error);
  CHECK_THROWS_WITH_AS(check_writable(dir.path.string()), doctest::Contains("it is a directory"), Error);
  CHECK_THROWS_WITH_AS(check_writable("-o"), doctest::Contains("begins with '-'"), Error);
  CHECK_THROWS_WITH_AS(check_writable("/dev/fd/987654"), doctest::Contains("cannot write /dev/fd/987654"), Error);
  CHECK(dir.names() == std::set<std::string>{"old.json", "pipe"});
  CHECK(read(dir.file("old.json")) == "x");
}

TEST_CASE("a stop signal during a write removes its temporary file and ends the process by that signal") {
  TempDir dir;
  const pid_t child = ::fork();
  REQUIRE(child >= 0);
  if (child == 0) {
    std::signal(SIGTERM, SIG_DFL);  // doctest's crash handler is installed; a program's would not be
    remove_temp_files_on_stop_signals();
    AtomicFile out(dir.file("result.json"));
    std::fputs("half of it", out.stream());
    std::fflush(out.stream());
    std::raise(SIGTERM);
    ::_exit(0);  // not reached
  }
  int status = 0;
  REQUIRE(::waitpid(child, &status, 0) == child);
  CHECK(WIFSIGNALED(status));
  CHECK(WTERMSIG(status) == SIGTERM);
  CHECK(dir.names().empty());
}
