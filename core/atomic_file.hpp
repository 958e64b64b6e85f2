#pragma once
// Output that appears whole or not at all: bytes go to a temporary name beside the target ("NAME.tmp.PID", the pid
// keeps two processes writing one target apart), and only commit() renames them onto it, so a failed or interrupted
// write never leaves a half-written checkpoint, log, result, plot or video.

#include <cstdio>
#include <string>
#include <string_view>

namespace koop {

/// A file written under a temporary name in its target's directory; commit() moves it onto the target.
class AtomicFile {
 public:
  /// Creates the temporary file; throws koop::Error naming `path` if its directory cannot be written.
  explicit AtomicFile(std::string path);
  /// Removes the temporary file unless commit() ran.
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  /// The open temporary file.
  std::FILE* stream() { return file_; }
  /// The temporary file's name (for programs that write it themselves).
  const std::string& temp_path() const { return temp_; }
  /// Closes the stream, checks it, and renames the temporary file onto the target; throws koop::Error on failure.
  void commit();

 private:
  std::string path_, temp_;
  std::FILE* file_ = nullptr;
  bool committed_ = false;
};

/// Writes `bytes` to `path` through an AtomicFile; throws koop::Error naming `path` on failure, leaving any previous
/// file at `path` as it was.
void write_file_atomically(const std::string& path, std::string_view bytes);

/// A directory that appears whole or not at all: filled under a temporary name, renamed onto `path` by commit().
class AtomicDir {
 public:
  /// Creates the temporary directory; throws koop::Error if `path` exists and is not an empty directory, or if
  /// its parent cannot be written.
  explicit AtomicDir(std::string path);
  /// Removes the temporary directory and its files unless commit() ran.
  ~AtomicDir();
  AtomicDir(const AtomicDir&) = delete;
  AtomicDir& operator=(const AtomicDir&) = delete;

  /// The temporary directory to write into.
  const std::string& temp_path() const { return temp_; }
  /// Replaces `path` (absent or empty) with the temporary directory; throws koop::Error on failure.
  void commit();

 private:
  std::string path_, temp_;
  bool committed_ = false;
};

/// The message of `errno` (strerror).
std::string errno_text();

}  // namespace koop
