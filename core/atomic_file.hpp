#pragma once
// Output that appears whole or not at all: bytes go to a temporary file beside the target, created exclusively
// under an unguessable name ("NAME.tmp.XXXXXX", never following a link), and only commit() renames it onto the
// target, so a failed or interrupted write never leaves a half-written checkpoint, log, result, plot or video.
//
// What the target really is decides how it is written: a symbolic link is followed first (the link survives and
// its target is replaced); a character device or a FIFO (/dev/null, a named pipe) is written through, never
// replaced by a file; /dev/stdout, /dev/stderr and /dev/fd/N write to that descriptor of this process; a directory,
// socket or block device is refused with one line.

#include <cstdio>
#include <string>
#include <string_view>

namespace koop {

/// A file written under a temporary name in its target's directory; commit() moves it onto the target.
class AtomicFile {
 public:
  /// Creates the temporary file (or opens a device or FIFO to write through); throws koop::Error naming `path` if
  /// it cannot be written or is not something koop writes.
  explicit AtomicFile(std::string path);
  /// Removes the temporary file unless commit() ran.
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  /// The open temporary file (or the device or FIFO written through).
  std::FILE* stream() { return file_; }
  /// The name to write (for programs that write it themselves): the temporary file's, or the target's own name when
  /// it is written through.
  const std::string& temp_path() const { return temp_; }
  /// True when the target is a device, a FIFO or a descriptor, written through rather than replaced.
  bool writes_through() const { return through_; }
  /// True when the target is a descriptor of this process (/dev/stdout, /dev/fd/N), which a child process given
  /// temp_path() would not reach.
  bool writes_to_descriptor() const { return descriptor_; }
  /// Closes the stream, checks it, and renames the temporary file onto the target; throws koop::Error on failure.
  void commit();

 private:
  std::string path_, target_, temp_;
  std::FILE* file_ = nullptr;
  int slot_ = -1;  ///< where temp_ is registered for remove_temp_files_on_stop_signals(), or -1
  bool through_ = false, descriptor_ = false;
  bool committed_ = false;
};

/// Installs handlers for SIGINT, SIGTERM and SIGHUP that remove the temporary files of the writes in progress and
/// then end the process by the signal, as it would have ended. For programs with no handlers of their own (koop's
/// commands): a handler already installed is left alone, and one installed later replaces these.
void remove_temp_files_on_stop_signals();

/// Writes `bytes` to `path` through an AtomicFile; throws koop::Error naming `path` on failure, leaving any previous
/// file at `path` as it was.
void write_file_atomically(const std::string& path, std::string_view bytes);

/// Throws koop::Error, as AtomicFile would, if `path` cannot be written (a missing or read-only directory, a
/// directory, socket or block device in its place); leaves nothing behind and never waits on a FIFO. For commands
/// that check their outputs before they work.
void check_writable(const std::string& path);

/// A directory that appears whole or not at all: filled under a temporary name, renamed onto `path` by commit().
/// A `path` that is a symbolic link to a directory is followed: the link survives.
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
  std::string path_, target_, temp_;
  bool committed_ = false;
};

/// True if `file` is a temporary name AtomicFile gives a write of `name` in the same directory ("NAME.tmp.X..."):
/// what a write killed before its commit leaves behind.
bool is_atomic_temp_of(std::string_view file, std::string_view name);

/// The message of `errno` (strerror).
std::string errno_text();

}  // namespace koop
