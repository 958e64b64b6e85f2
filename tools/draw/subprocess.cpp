#include "tools/draw/subprocess.hpp"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <csignal>
#include <cstring>

#include "koop/core/error.hpp"

extern char** environ;

namespace koop::draw {

namespace {

std::vector<char*> c_argv(const std::vector<std::string>& argv) {
  std::vector<char*> out;
  for (const std::string& a : argv) out.push_back(const_cast<char*>(a.c_str()));
  out.push_back(nullptr);
  return out;
}

/// Spawn file actions that close themselves.
struct FileActions {
  FileActions() { posix_spawn_file_actions_init(&actions); }
  ~FileActions() { posix_spawn_file_actions_destroy(&actions); }
  FileActions(const FileActions&) = delete;
  FileActions& operator=(const FileActions&) = delete;
  posix_spawn_file_actions_t actions;
};

int wait_for(pid_t pid) {
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0)
    if (errno != EINTR) return -1;
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  if (WIFSIGNALED(status)) return 128 + WTERMSIG(status);
  return -1;
}

}  // namespace

ChildProcess::ChildProcess(const std::vector<std::string>& argv) {
  int fds[2];
  if (::pipe2(fds, O_CLOEXEC) != 0) throw Error(std::string("cannot start ") + argv[0] + ": " + std::strerror(errno));
  log_ = std::tmpfile();
  if (!log_) {
    ::close(fds[0]);
    ::close(fds[1]);
    throw Error(std::string("cannot start ") + argv[0] + ": no temporary file for its output");
  }
  FileActions fa;
  posix_spawn_file_actions_adddup2(&fa.actions, fds[0], STDIN_FILENO);
  posix_spawn_file_actions_adddup2(&fa.actions, ::fileno(log_), STDOUT_FILENO);
  posix_spawn_file_actions_adddup2(&fa.actions, ::fileno(log_), STDERR_FILENO);
  // Its own process group: Ctrl-C reaches koop alone, which then stops the program and removes its output.
  posix_spawnattr_t attr;
  posix_spawnattr_init(&attr);
  posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETPGROUP);
  posix_spawnattr_setpgroup(&attr, 0);
  std::vector<char*> args = c_argv(argv);
  pid_t pid = -1;
  const int err = ::posix_spawnp(&pid, args[0], &fa.actions, &attr, args.data(), environ);
  posix_spawnattr_destroy(&attr);
  ::close(fds[0]);
  if (err != 0) {
    ::close(fds[1]);
    if (err == ENOENT) return;  // not installed: started() says so
    throw Error(std::string("cannot start ") + argv[0] + ": " + std::strerror(err));
  }
  pid_ = pid;
  input_ = fds[1];
  // A program that exits early must not kill us through SIGPIPE: write() then fails and we report its error.
  std::signal(SIGPIPE, SIG_IGN);
}

ChildProcess::~ChildProcess() {
  if (pid_ > 0 && status_ < 0) wait();
  if (input_ >= 0) ::close(input_);
  if (log_) std::fclose(log_);
}

bool ChildProcess::write(const void* data, std::size_t size) {
  const auto* p = static_cast<const char*>(data);
  while (size > 0) {
    const ssize_t n = ::write(input_, p, size);
    if (n < 0) {
      if (errno == EINTR) continue;
      return false;
    }
    p += n;
    size -= static_cast<std::size_t>(n);
  }
  return true;
}

int ChildProcess::wait() {
  if (status_ >= 0 || pid_ <= 0) return status_;
  if (input_ >= 0) ::close(input_);
  input_ = -1;
  status_ = wait_for(pid_);
  return status_;
}

std::string ChildProcess::last_output_line() const {
  if (!log_) return "";
  std::fflush(log_);
  std::rewind(log_);
  std::string text;
  char buffer[4096];
  for (std::size_t n; (n = std::fread(buffer, 1, sizeof buffer, log_)) > 0;) text.append(buffer, n);
  while (!text.empty() && (text.back() == '\n' || text.back() == '\r' || text.back() == ' ')) text.pop_back();
  const std::size_t newline = text.find_last_of('\n');
  return newline == std::string::npos ? text : text.substr(newline + 1);
}

std::optional<std::string> program_output(const std::vector<std::string>& argv) {
  int fds[2];
  if (::pipe2(fds, O_CLOEXEC) != 0) return std::nullopt;
  FileActions fa;
  posix_spawn_file_actions_adddup2(&fa.actions, fds[1], STDOUT_FILENO);
  posix_spawn_file_actions_addopen(&fa.actions, STDERR_FILENO, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&fa.actions, STDIN_FILENO, "/dev/null", O_RDONLY, 0);
  std::vector<char*> args = c_argv(argv);
  pid_t pid = -1;
  const int err = ::posix_spawnp(&pid, args[0], &fa.actions, nullptr, args.data(), environ);
  ::close(fds[1]);
  if (err != 0) {
    ::close(fds[0]);
    return std::nullopt;
  }
  std::string out;
  char buffer[4096];
  for (;;) {
    const ssize_t n = ::read(fds[0], buffer, sizeof buffer);
    if (n > 0) out.append(buffer, static_cast<std::size_t>(n));
    else if (n == 0 || errno != EINTR) break;
  }
  ::close(fds[0]);
  wait_for(pid);
  return out;
}

}  // namespace koop::draw
