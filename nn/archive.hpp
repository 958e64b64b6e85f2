#pragma once
// A named collection of matrices, integers and texts saved in koop's versioned, checksummed binary format.
//
// Layout (little-endian): "KOOPARCH" | u32 version | u32 entry count | entries | u64 FNV-1a of all preceding
// bytes. An entry is u8 kind | u32 name length | name | payload: f32/f64 matrices as i64 rows, i64 cols and
// column-major data; i64 as 8 bytes; text as u64 length and bytes. Files are written to a temporary name and
// renamed, so a reader never sees half a file.

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "koop/tape/tape.hpp"

namespace koop::nn {

/// The largest archive file Archive::load reads (4 GiB): what a run must keep its checkpoints under.
inline constexpr std::uintmax_t kMaxArchiveBytes = std::uintmax_t{1} << 32;

class Archive {
 public:
  static constexpr std::uint32_t kVersion = 1;

  /// Stores a matrix under `name` (replacing any entry of that name).
  template <class S>
  void put(const std::string& name, const Matrix<S>& m);
  /// Stores an integer.
  void put_int(const std::string& name, std::int64_t v);
  /// Stores a text.
  void put_text(const std::string& name, const std::string& v);

  /// Whether an entry called `name` exists.
  bool has(const std::string& name) const { return entries_.count(name) != 0; }
  /// Whether `name` is a matrix of scalar type S.
  template <class S>
  bool has_matrix(const std::string& name) const;
  /// The matrix `name`; throws koop::Error if missing or stored with another scalar type.
  template <class S>
  const Matrix<S>& get(const std::string& name) const;
  /// The matrix `name` as scalar type S, converted if it was stored as the other one (double to float rounds to
  /// nearest); throws koop::Error if missing, not a matrix, or a double beyond float's range.
  template <class S>
  Matrix<S> get_as(const std::string& name) const;
  /// The integer `name`; throws if missing.
  std::int64_t get_int(const std::string& name) const;
  /// The text `name`; throws if missing.
  const std::string& get_text(const std::string& name) const;
  /// Names of all entries, sorted.
  std::vector<std::string> names() const;

  /// Writes the archive atomically (temp file + rename); throws koop::Error naming the path on failure.
  void save(const std::string& path) const;
  /// Reads and verifies an archive; throws koop::Error saying what is wrong (missing, not a regular file, larger
  /// than kMaxArchiveBytes, not an archive — told from its first bytes, before the rest is read —, other version,
  /// checksum mismatch, truncated).
  static Archive load(const std::string& path);
  /// The archive as bytes (what save() writes).
  std::string to_bytes() const;
  /// Parses bytes written by to_bytes(); `source` names them in errors.
  static Archive from_bytes(const std::string& bytes, const std::string& source);

 private:
  enum class Kind : std::uint8_t { F32 = 1, F64 = 2, Int = 3, Text = 4 };
  struct Entry {
    Kind kind;
    Matrix<float> f32;
    Matrix<double> f64;
    std::int64_t i = 0;
    std::string text;
  };
  const Entry& find(const std::string& name) const;
  std::map<std::string, Entry> entries_;
};

}  // namespace koop::nn
