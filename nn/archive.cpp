#include "koop/nn/archive.hpp"

#include <limits>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <fmt/format.h>

#include "koop/core/atomic_file.hpp"

namespace koop::nn {

namespace {

constexpr char kMagic[8] = {'K', 'O', 'O', 'P', 'A', 'R', 'C', 'H'};

std::uint64_t fnv1a(const char* data, std::size_t n) {
  std::uint64_t h = 0xcbf29ce484222325ull;
  for (std::size_t i = 0; i < n; ++i) h = (h ^ static_cast<unsigned char>(data[i])) * 0x100000001b3ull;
  return h;
}

template <class T>
void write_pod(std::string& out, T v) {
  char buf[sizeof(T)];
  std::memcpy(buf, &v, sizeof(T));
  out.append(buf, sizeof(T));
}

/// Reads from a byte string with bounds checks; every overrun is reported as truncation.
class Reader {
 public:
  Reader(const std::string& bytes, std::size_t end, const std::string& source)
      : bytes_(bytes), end_(end), source_(source) {}
  template <class T>
  T pod() {
    T v;
    need(sizeof(T));
    std::memcpy(&v, bytes_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  std::string text(std::uint64_t n) {
    need(n);
    std::string s = bytes_.substr(pos_, n);
    pos_ += n;
    return s;
  }
  template <class S>
  Matrix<S> matrix() {
    auto rows = pod<std::int64_t>(), cols = pod<std::int64_t>();
    // Each dimension is bounded by the file's size too: an empty 0 x 2^62 matrix holds no bytes, but a loop over its
    // columns would never end.
    const auto bytes = static_cast<std::int64_t>(end_);
    if (rows < 0 || cols < 0 || rows > bytes || cols > bytes || (cols > 0 && rows > bytes / cols))
      throw Error(fmt::format("{}: corrupt archive (a matrix claims {}x{} entries)", source_, rows, cols));
    Matrix<S> m(rows, cols);
    const auto n = static_cast<std::size_t>(rows * cols) * sizeof(S);
    need(n);
    if (n) std::memcpy(m.data(), bytes_.data() + pos_, n);  // an empty matrix has no storage to copy into
    pos_ += n;
    return m;
  }
  bool at_end() const { return pos_ == end_; }
  void seek(std::size_t p) { pos_ = p; }

 private:
  void need(std::uint64_t n) const {
    if (n > end_ - pos_) throw Error(fmt::format("{}: truncated archive", source_));
  }
  const std::string& bytes_;
  std::size_t end_;
  const std::string& source_;
  std::size_t pos_ = 0;
};

}  // namespace

template <class S>
void Archive::put(const std::string& name, const Matrix<S>& m) {
  Entry e;
  if constexpr (std::is_same_v<S, float>) {
    e.kind = Kind::F32;
    e.f32 = m;
  } else {
    e.kind = Kind::F64;
    e.f64 = m;
  }
  entries_[name] = std::move(e);
}

void Archive::put_int(const std::string& name, std::int64_t v) {
  Entry e;
  e.kind = Kind::Int;
  e.i = v;
  entries_[name] = std::move(e);
}

void Archive::put_text(const std::string& name, const std::string& v) {
  Entry e;
  e.kind = Kind::Text;
  e.text = v;
  entries_[name] = std::move(e);
}

const Archive::Entry& Archive::find(const std::string& name) const {
  auto it = entries_.find(name);
  if (it == entries_.end()) throw Error(fmt::format("archive has no entry '{}'", name));
  return it->second;
}

template <class S>
bool Archive::has_matrix(const std::string& name) const {
  auto it = entries_.find(name);
  return it != entries_.end() && it->second.kind == (std::is_same_v<S, float> ? Kind::F32 : Kind::F64);
}

template <class S>
const Matrix<S>& Archive::get(const std::string& name) const {
  const Entry& e = find(name);
  if constexpr (std::is_same_v<S, float>) {
    if (e.kind != Kind::F32) throw Error(fmt::format("archive entry '{}' is not a float matrix", name));
    return e.f32;
  } else {
    if (e.kind != Kind::F64) throw Error(fmt::format("archive entry '{}' is not a double matrix", name));
    return e.f64;
  }
}

template <class S>
Matrix<S> Archive::get_as(const std::string& name) const {
  const Entry& e = find(name);
  if (e.kind == Kind::F32) return e.f32.template cast<S>();
  if (e.kind != Kind::F64) throw Error(fmt::format("archive entry '{}' is not a matrix", name));
  if constexpr (std::is_same_v<S, float>) {
    const double most = static_cast<double>(std::numeric_limits<float>::max());
    if ((e.f64.array().abs() > most).any())
      throw Error(fmt::format("archive entry '{}' holds a value beyond float's range", name));
  }
  return e.f64.template cast<S>();
}

std::int64_t Archive::get_int(const std::string& name) const {
  const Entry& e = find(name);
  if (e.kind != Kind::Int) throw Error(fmt::format("archive entry '{}' is not an integer", name));
  return e.i;
}

const std::string& Archive::get_text(const std::string& name) const {
  const Entry& e = find(name);
  if (e.kind != Kind::Text) throw Error(fmt::format("archive entry '{}' is not a text", name));
  return e.text;
}

std::vector<std::string> Archive::names() const {
  std::vector<std::string> out;
  for (const auto& [k, v] : entries_) out.push_back(k);
  return out;
}

std::string Archive::to_bytes() const {
  std::string out(kMagic, sizeof(kMagic));
  write_pod(out, kVersion);
  write_pod(out, static_cast<std::uint32_t>(entries_.size()));
  for (const auto& [name, e] : entries_) {
    write_pod(out, static_cast<std::uint8_t>(e.kind));
    write_pod(out, static_cast<std::uint32_t>(name.size()));
    out += name;
    auto put_matrix = [&](const auto& m) {
      write_pod(out, static_cast<std::int64_t>(m.rows()));
      write_pod(out, static_cast<std::int64_t>(m.cols()));
      if (m.size())
        out.append(reinterpret_cast<const char*>(m.data()), sizeof(m(0, 0)) * static_cast<std::size_t>(m.size()));
    };
    switch (e.kind) {
      case Kind::F32: put_matrix(e.f32); break;
      case Kind::F64: put_matrix(e.f64); break;
      case Kind::Int: write_pod(out, e.i); break;
      case Kind::Text:
        write_pod(out, static_cast<std::uint64_t>(e.text.size()));
        out += e.text;
        break;
    }
  }
  write_pod(out, fnv1a(out.data(), out.size()));
  return out;
}

Archive Archive::from_bytes(const std::string& bytes, const std::string& source) {
  const std::size_t header = sizeof(kMagic) + 8, trailer = 8;
  if (bytes.size() < sizeof(kMagic) || std::memcmp(bytes.data(), kMagic, sizeof(kMagic)) != 0)
    throw Error(fmt::format("{}: not a koop archive", source));
  if (bytes.size() < header + trailer) throw Error(fmt::format("{}: truncated archive", source));
  const std::size_t body = bytes.size() - trailer;
  Reader r(bytes, bytes.size(), source);
  r.seek(sizeof(kMagic));
  const auto version = r.pod<std::uint32_t>();
  if (version != kVersion)
    throw Error(fmt::format("{}: archive version {}, this koop reads version {}", source, version, kVersion));
  r.seek(body);
  if (r.pod<std::uint64_t>() != fnv1a(bytes.data(), body))
    throw Error(fmt::format("{}: checksum mismatch (the file is corrupt or truncated)", source));

  Reader in(bytes, body, source);
  in.seek(sizeof(kMagic) + 4);
  const auto count = in.pod<std::uint32_t>();
  Archive a;
  for (std::uint32_t k = 0; k < count; ++k) {
    const auto kind = static_cast<Kind>(in.pod<std::uint8_t>());
    const std::string name = in.text(in.pod<std::uint32_t>());
    switch (kind) {
      case Kind::F32: a.put(name, in.matrix<float>()); break;
      case Kind::F64: a.put(name, in.matrix<double>()); break;
      case Kind::Int: a.put_int(name, in.pod<std::int64_t>()); break;
      case Kind::Text: a.put_text(name, in.text(in.pod<std::uint64_t>())); break;
      default: throw Error(fmt::format("{}: corrupt archive (unknown entry kind {})", source, static_cast<int>(kind)));
    }
  }
  if (!in.at_end()) throw Error(fmt::format("{}: corrupt archive (trailing bytes)", source));
  return a;
}

void Archive::save(const std::string& path) const { write_file_atomically(path, to_bytes()); }

Archive Archive::load(const std::string& path) {
  // Checked before opening: a FIFO would block the open, a device or a directory would read forever or fail oddly.
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);
  if (!std::filesystem::exists(status)) throw Error(fmt::format("cannot read {}: no such file", path));
  if (!std::filesystem::is_regular_file(status)) throw Error(fmt::format("{}: not a regular file", path));
  std::ifstream f(path, std::ios::binary);
  if (!f) throw Error(fmt::format("cannot read {}", path));
  // The magic first: a file that is no archive is refused after 8 bytes, however large it is.
  char magic[sizeof(kMagic)] = {};
  f.read(magic, sizeof magic);
  if (f.gcount() != static_cast<std::streamsize>(sizeof magic) || std::memcmp(magic, kMagic, sizeof magic) != 0)
    throw Error(fmt::format("{}: not a koop archive", path));
  const std::uintmax_t size = std::filesystem::file_size(path, ec);
  if (!ec && size > kMaxArchiveBytes)
    throw Error(fmt::format("{}: {:.1f} GiB, larger than the {} GiB koop reads", path,
                            static_cast<double>(size) / (1 << 30), kMaxArchiveBytes >> 30));
  std::ostringstream ss;
  ss.write(magic, sizeof magic);
  ss << f.rdbuf();
  return from_bytes(ss.str(), path);
}

template void Archive::put<float>(const std::string&, const Matrix<float>&);
template void Archive::put<double>(const std::string&, const Matrix<double>&);
template bool Archive::has_matrix<float>(const std::string&) const;
template bool Archive::has_matrix<double>(const std::string&) const;
template const Matrix<float>& Archive::get<float>(const std::string&) const;
template const Matrix<double>& Archive::get<double>(const std::string&) const;
template Matrix<float> Archive::get_as<float>(const std::string&) const;
template Matrix<double> Archive::get_as<double>(const std::string&) const;

}  // namespace koop::nn
