#pragma once
// Files that appear whole or not at all: the bytes go to a temporary name beside the target, which a rename then
// replaces, so an interrupted or failed write never leaves a half-written checkpoint, log or result.

#include <string>
#include <string_view>

namespace koop::nn {

/// Writes `bytes` to `path` through a temporary file and a rename; throws koop::Error naming `path` on failure,
/// leaving any previous file at `path` as it was.
void write_file_atomically(const std::string& path, std::string_view bytes);

}  // namespace koop::nn
