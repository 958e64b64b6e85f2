#include "tools/draw/atomic_file.hpp"

#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <system_error>

#include "tape/error.hpp"

namespace fs = std::filesystem;

namespace koop::draw {

namespace {

/// `base` less the umask: what open() or mkdir() would give; mkstemp's 0600 and mkdtemp's 0700 are too private
/// for pictures.
mode_t less_umask(mode_t base) {
  const mode_t mask = ::umask(0);
  ::umask(mask);
  return base & ~mask;
}

/// `path` without trailing slashes ("out/" -> "out"), so that its parent and sibling names are well defined.
std::string without_trailing_slash(std::string path) {
  while (path.size() > 1 && path.back() == '/') path.pop_back();
  return path;
}

}  // namespace

std::string errno_text() { return std::strerror(errno); }

AtomicFile::AtomicFile(std::string path) : path_(std::move(path)) {
  std::error_code ec;
  if (fs::is_directory(path_, ec)) throw Error("cannot write " + path_ + ": it is a directory");
  std::string pattern = path_ + ".tmp-XXXXXX";
  const int fd = ::mkstemp(pattern.data());
  if (fd < 0) throw Error("cannot write " + path_ + ": " + errno_text());
  temp_ = pattern;
  ::fchmod(fd, less_umask(0666));
  file_ = ::fdopen(fd, "wb");
  if (!file_) {
    ::close(fd);
    ::unlink(temp_.c_str());
    throw Error("cannot write " + path_ + ": " + errno_text());
  }
}

AtomicFile::~AtomicFile() {
  if (file_) std::fclose(file_);
  if (!committed_) ::unlink(temp_.c_str());
}

void AtomicFile::commit() {
  const bool written = std::fflush(file_) == 0 && !std::ferror(file_);
  const int close_status = std::fclose(file_);
  file_ = nullptr;
  if (!written || close_status != 0) throw Error("cannot write " + path_ + ": " + errno_text());
  if (std::rename(temp_.c_str(), path_.c_str()) != 0) throw Error("cannot write " + path_ + ": " + errno_text());
  committed_ = true;
}

AtomicDir::AtomicDir(std::string path) : path_(without_trailing_slash(std::move(path))) {
  std::error_code ec;
  if (fs::exists(path_, ec)) {
    if (!fs::is_directory(path_, ec)) throw Error("cannot write frames to " + path_ + ": it is a file");
    if (!fs::is_empty(path_, ec)) throw Error(path_ + "/ is not empty (frames go into a new or empty directory)");
  }
  std::string pattern = path_ + ".tmp-XXXXXX";
  if (!::mkdtemp(pattern.data())) throw Error("cannot write frames to " + path_ + "/: " + errno_text());
  temp_ = pattern;
  ::chmod(temp_.c_str(), less_umask(0777));
}

AtomicDir::~AtomicDir() {
  if (committed_) return;
  std::error_code ec;
  fs::remove_all(temp_, ec);
}

void AtomicDir::commit() {
  std::error_code ec;
  if (fs::exists(path_, ec) && !fs::remove(path_, ec))  // remove() only takes an empty directory
    throw Error("cannot replace " + path_ + "/: " + (ec ? ec.message() : "it is not empty"));
  if (std::rename(temp_.c_str(), path_.c_str()) != 0)
    throw Error("cannot write frames to " + path_ + "/: " + errno_text());
  committed_ = true;
}

}  // namespace koop::draw
