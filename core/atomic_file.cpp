#include "core/atomic_file.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <system_error>

#include "core/error.hpp"

namespace fs = std::filesystem;

namespace koop {

namespace {

/// `base` less the umask: what mkdir() would give; mkdtemp's 0700 is too private for frames.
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
  temp_ = path_ + ".tmp." + std::to_string(static_cast<long>(::getpid()));
  const int fd = ::open(temp_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0666);
  if (fd < 0) throw Error("cannot write " + path_ + ": " + errno_text());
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

void write_file_atomically(const std::string& path, std::string_view bytes) {
  AtomicFile out(path);
  if (std::fwrite(bytes.data(), 1, bytes.size(), out.stream()) != bytes.size())
    throw Error("cannot write " + path + ": " + errno_text());
  out.commit();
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

}  // namespace koop
