#pragma once
// Running helper programs (ffmpeg) without a shell: arguments are passed as they are, so no quoting problems.

#include <sys/types.h>

#include <cstdio>
#include <optional>
#include <string>
#include <vector>

namespace koop::draw {

/// A running program whose standard input is a pipe from us and whose output goes to a temporary log.
class ChildProcess {
 public:
  /// Starts argv[0], looked up on PATH. A program that is not found leaves started() false, so that the caller
  /// can name the package to install; other failures throw koop::Error.
  explicit ChildProcess(const std::vector<std::string>& argv);
  /// Closes the pipe and waits for the program if wait() was not called.
  ~ChildProcess();
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;

  /// False when the program was not found on PATH.
  bool started() const { return pid_ > 0; }
  /// Writes all of `data` to the program's input; false if the program has stopped reading.
  bool write(const void* data, std::size_t size);
  /// Closes the program's input and waits for it; returns its exit status (128 + signal if killed).
  int wait();
  /// The last non-empty line the program printed (its error message when it fails).
  std::string last_output_line() const;

 private:
  pid_t pid_ = -1;
  int input_ = -1;
  std::FILE* log_ = nullptr;
  int status_ = -1;
};

/// Runs a program to completion and returns what it printed on standard output; nullopt if it was not found.
std::optional<std::string> program_output(const std::vector<std::string>& argv);

}  // namespace koop::draw
