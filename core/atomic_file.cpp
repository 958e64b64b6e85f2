#include "koop/core/atomic_file.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cctype>
#include <cerrno>
#include <csignal>
#include <climits>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <system_error>

#include "koop/core/error.hpp"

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
    if (static_cast<std::size_t>(n) == link.size()) throw Error("cannot write " + path + ": a link target too long");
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

namespace {

/// Where a write of `path` lands and how: what AtomicFile and check_writable both go by.
struct Target {
  enum class Kind { NewFile, ReplacedFile, Node, Descriptor } kind = Kind::NewFile;
  std::string path;  ///< `path` with its links followed
  int descriptor = -1;  ///< for Kind::Descriptor
  mode_t mode = 0;      ///< for Kind::ReplacedFile: the permissions the rename keeps
};

/// Classifies `path`; throws koop::Error naming it for an empty name, one like a flag, and a directory, socket or
/// block device.
Target target_of(const std::string& path) {
  if (path.empty()) throw Error("cannot write a file with an empty name");
  if (path.front() == '-')  // a flag given without its value, most likely
    throw Error("cannot write " + path + ": the name begins with '-', as flags do (give ./" + path +
                " to mean a file)");
  Target t;
  t.path = follow_links(path);
  if ((t.descriptor = own_descriptor(t.path)) >= 0) {
    t.kind = Target::Kind::Descriptor;
    return t;
  }
  struct stat st {};
  if (::stat(t.path.c_str(), &st) != 0) {
    if (errno != ENOENT) throw Error("cannot write " + path + ": " + errno_text());
    return t;
  }
  if (S_ISCHR(st.st_mode) || S_ISFIFO(st.st_mode)) {
    t.kind = Target::Kind::Node;
  } else if (S_ISREG(st.st_mode)) {
    t.kind = Target::Kind::ReplacedFile;
    t.mode = st.st_mode & 07777;
  } else {
    throw Error("cannot write " + path + ": it is " + kind_of(st.st_mode));
  }
  return t;
}

/// The temporary files of the writes in progress, for the stop-signal handler: a fixed table of pointers that the
/// handler reads without locks (a write that finds no free slot just goes unregistered).
constexpr int kTempSlots = 64;
std::atomic<const char*> g_temp_files[kTempSlots];

int register_temp(const std::string& name) {
  for (int i = 0; i < kTempSlots; ++i) {
    const char* none = nullptr;
    if (g_temp_files[i].compare_exchange_strong(none, name.c_str())) return i;
  }
  return -1;
}

void unregister_temp(int slot) {
  if (slot >= 0) g_temp_files[slot].store(nullptr);
}

extern "C" void remove_temps_and_reraise(int sig) {
  // Only async-signal-safe calls: unlink, signal, raise.
  for (std::atomic<const char*>& slot : g_temp_files)
    if (const char* name = slot.load()) ::unlink(name);
  std::signal(sig, SIG_DFL);
  std::raise(sig);
}

/// A new temporary file beside `target` (O_EXCL, which mkostemp uses, fails on any existing name, a planted link
/// included, and never follows one); returns its descriptor and sets `name`, or -1 with errno set.
int create_temp(const std::string& target, std::string& name) {
  name = target + ".tmp.XXXXXX";
  return ::mkostemp(name.data(), O_CLOEXEC);
}

}  // namespace

AtomicFile::AtomicFile(std::string path) : path_(std::move(path)) {
  const auto fail = [&] { return Error("cannot write " + path_ + ": " + errno_text()); };
  const Target t = target_of(path_);
  target_ = t.path;
  int fd = -1;
  switch (t.kind) {
    case Target::Kind::Descriptor:
      // What the process printed before goes out first; the copy's closing leaves the process's stream open.
      std::fflush(stdout);
      std::fflush(stderr);
      fd = ::fcntl(t.descriptor, F_DUPFD_CLOEXEC, 3);
      break;
    case Target::Kind::Node:
      fd = ::open(target_.c_str(), O_WRONLY | O_NOCTTY | O_CLOEXEC);
      break;
    case Target::Kind::NewFile:
    case Target::Kind::ReplacedFile:
      fd = create_temp(target_, temp_);
      break;
  }
  if (fd < 0) throw fail();
  descriptor_ = t.kind == Target::Kind::Descriptor;
  through_ = descriptor_ || t.kind == Target::Kind::Node;
  if (through_) temp_ = target_;
  else slot_ = register_temp(temp_);
  // The file a rename replaces keeps its permissions; a new one gets what open() would give it.
  const bool chmod_failed =
      !through_ && ::fchmod(fd, t.kind == Target::Kind::ReplacedFile ? t.mode : less_umask(0666)) != 0;
  file_ = chmod_failed ? nullptr : ::fdopen(fd, "wb");
  if (!file_) {
    const Error error = fail();
    ::close(fd);
    unregister_temp(slot_);
    if (!through_) ::unlink(temp_.c_str());
    throw error;
  }
}

void remove_temp_files_on_stop_signals() {
  for (const int sig : {SIGINT, SIGTERM, SIGHUP}) {
    struct sigaction old {};
    if (::sigaction(sig, nullptr, &old) != 0 || old.sa_handler != SIG_DFL) continue;
    struct sigaction sa {};
    sa.sa_handler = remove_temps_and_reraise;
    sigemptyset(&sa.sa_mask);
    ::sigaction(sig, &sa, nullptr);
  }
}

void check_writable(const std::string& path) {
  const Target t = target_of(path);
  if (t.kind == Target::Kind::Node) {  // not opened here: a FIFO would wait for its reader
    if (::access(t.path.c_str(), W_OK) != 0) throw Error("cannot write " + path + ": " + errno_text());
    return;
  }
  if (t.kind == Target::Kind::Descriptor) {
    const int flags = ::fcntl(t.descriptor, F_GETFL);
    if (flags < 0) throw Error("cannot write " + path + ": " + errno_text());
    if ((flags & O_ACCMODE) == O_RDONLY) throw Error("cannot write " + path + ": it is open for reading only");
    return;
  }
  std::string name;
  const int fd = create_temp(t.path, name);
  if (fd < 0) throw Error("cannot write " + path + ": " + errno_text());
  ::close(fd);
  ::unlink(name.c_str());
}

AtomicFile::~AtomicFile() {
  if (file_) std::fclose(file_);
  unregister_temp(slot_);
  if (!committed_ && !through_) ::unlink(temp_.c_str());
}

void AtomicFile::commit() {
  if (descriptor_) {  // the process's own output so far, then this file's
    std::fflush(stdout);
    std::fflush(stderr);
  }
  const bool written = std::fflush(file_) == 0 && !std::ferror(file_);
  const int close_status = std::fclose(file_);
  file_ = nullptr;
  if (!written || close_status != 0) throw Error("cannot write " + path_ + ": " + errno_text());
  if (!through_ && std::rename(temp_.c_str(), target_.c_str()) != 0)
    throw Error("cannot write " + path_ + ": " + errno_text());
  unregister_temp(slot_);  // the name is the target's now: a stop from here on leaves it
  slot_ = -1;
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
