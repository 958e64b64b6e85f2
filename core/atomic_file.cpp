#include "core/atomic_file.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cctype>
#include <cerrno>
#include <climits>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <system_error>

#include "core/error.hpp"

namespace fs = std::filesystem;

namespace koop {

namespace {

/// `base` less the umask: what open() and mkdir() would give; mkstemp's and mkdtemp's 0600/0700 are too private.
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

/// The descriptor of this process that `path` spells (/dev/stdout, /dev/stderr, /dev/fd/N, /proc/self/fd/N), or -1.
int own_descriptor(const std::string& path) {
  if (path == "/dev/stdout") return STDOUT_FILENO;
  if (path == "/dev/stderr") return STDERR_FILENO;
  for (const std::string_view prefix : {"/dev/fd/", "/proc/self/fd/", "/proc/thread-self/fd/"}) {
    if (path.size() <= prefix.size() || path.compare(0, prefix.size(), prefix) != 0) continue;
    const std::string digits = path.substr(prefix.size());
    if (digits.size() > 9 || digits.find_first_not_of("0123456789") != std::string::npos) return -1;
    return std::atoi(digits.c_str());
  }
  return -1;
}

/// The name a write of `path` lands on: `path` with every symbolic link of its last component followed (at most
/// 40, as the kernel allows), so that the link itself survives the rename. Stops at a spelling of a descriptor.
std::string follow_links(const std::string& path) {
  std::string p = path;
  for (int hop = 0; hop <= 40; ++hop) {
    struct stat st {};
    if (own_descriptor(p) >= 0 || ::lstat(p.c_str(), &st) != 0 || !S_ISLNK(st.st_mode)) return p;
    std::string link(PATH_MAX, '\0');
    const ssize_t n = ::readlink(p.c_str(), link.data(), link.size());
    if (n < 0) throw Error("cannot write " + path + ": " + errno_text());
    link.resize(static_cast<std::size_t>(n));
    p = link.front() == '/' ? link : (fs::path(p).parent_path() / link).string();
  }
  throw Error("cannot write " + path + ": too many levels of symbolic links");
}

/// What a file type is called in a message.
const char* kind_of(mode_t mode) {
  if (S_ISDIR(mode)) return "a directory";
  if (S_ISSOCK(mode)) return "a socket";
  if (S_ISBLK(mode)) return "a block device";
  return "not a regular file, device or FIFO";
}

}  // namespace

std::string errno_text() { return std::strerror(errno); }

bool is_atomic_temp_of(std::string_view file, std::string_view name) {
  const std::size_t n = name.size() + 5;  // NAME + ".tmp."
  if (file.size() <= n || file.substr(0, name.size()) != name || file.substr(name.size(), 5) != ".tmp.") return false;
  for (const char c : file.substr(n))
    if (!std::isalnum(static_cast<unsigned char>(c))) return false;
  return true;
}

AtomicFile::AtomicFile(std::string path) : path_(std::move(path)) {
  const auto fail = [&] { return Error("cannot write " + path_ + ": " + errno_text()); };
  if (path_.empty()) throw Error("cannot write a file with an empty name");
  target_ = follow_links(path_);
  int fd = -1;
  if (const int own = own_descriptor(target_); own >= 0) {
    fd = ::fcntl(own, F_DUPFD_CLOEXEC, 3);  // a copy: closing it leaves the process's stream open
    if (fd < 0) throw fail();
    through_ = true;
    temp_ = target_;
  } else {
    struct stat st {};
    const bool exists = ::stat(target_.c_str(), &st) == 0;
    if (!exists && errno != ENOENT) throw fail();
    if (exists && (S_ISCHR(st.st_mode) || S_ISFIFO(st.st_mode))) {
      fd = ::open(target_.c_str(), O_WRONLY | O_NOCTTY | O_CLOEXEC);
      if (fd < 0) throw fail();
      through_ = true;
      temp_ = target_;
    } else if (exists && !S_ISREG(st.st_mode)) {
      throw Error("cannot write " + path_ + ": it is " + kind_of(st.st_mode));
    } else {
      // O_EXCL (which mkostemp uses) fails on any existing name, a planted link included, and never follows one.
      std::string name = target_ + ".tmp.XXXXXX";
      fd = ::mkostemp(name.data(), O_CLOEXEC);
      if (fd < 0) throw fail();
      temp_ = std::move(name);
      // The file a rename replaces keeps its permissions; a new one gets what open() would give it.
      if (::fchmod(fd, exists ? (st.st_mode & 07777) : less_umask(0666)) != 0) {
        const Error error = fail();
        ::close(fd);
        ::unlink(temp_.c_str());
        throw error;
      }
    }
  }
  file_ = ::fdopen(fd, "wb");
  if (!file_) {
    const Error error = fail();
    ::close(fd);
    if (!through_) ::unlink(temp_.c_str());
    throw error;
  }
}

AtomicFile::~AtomicFile() {
  if (file_) std::fclose(file_);
  if (!committed_ && !through_) ::unlink(temp_.c_str());
}

void AtomicFile::commit() {
  const bool written = std::fflush(file_) == 0 && !std::ferror(file_);
  const int close_status = std::fclose(file_);
  file_ = nullptr;
  if (!written || close_status != 0) throw Error("cannot write " + path_ + ": " + errno_text());
  if (!through_ && std::rename(temp_.c_str(), target_.c_str()) != 0)
    throw Error("cannot write " + path_ + ": " + errno_text());
  committed_ = true;
}

void write_file_atomically(const std::string& path, std::string_view bytes) {
  AtomicFile out(path);
  if (std::fwrite(bytes.data(), 1, bytes.size(), out.stream()) != bytes.size())
    throw Error("cannot write " + path + ": " + errno_text());
  out.commit();
}

AtomicDir::AtomicDir(std::string path) : path_(without_trailing_slash(std::move(path))) {
  target_ = follow_links(path_);
  std::error_code ec;
  if (fs::exists(target_, ec)) {
    if (!fs::is_directory(target_, ec)) throw Error("cannot write frames to " + path_ + ": it is a file");
    if (!fs::is_empty(target_, ec)) throw Error(path_ + "/ is not empty (frames go into a new or empty directory)");
  }
  std::string pattern = target_ + ".tmp-XXXXXX";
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
  if (fs::exists(target_, ec) && !fs::remove(target_, ec))  // remove() only takes an empty directory
    throw Error("cannot replace " + path_ + "/: " + (ec ? ec.message() : "it is not empty"));
  if (std::rename(temp_.c_str(), target_.c_str()) != 0)
    throw Error("cannot write frames to " + path_ + "/: " + errno_text());
  committed_ = true;
}

}  // namespace koop
