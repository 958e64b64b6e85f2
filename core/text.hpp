#pragma once
// Text from the user as a one-line message quotes it: printable, and short even when the input is not.

#include <cstddef>
#include <string>
#include <string_view>

namespace koop {

/// `text` for a message: control characters as \xNN, and at most `max` bytes of it, then "... (N bytes)".
inline std::string shown(std::string_view text, std::size_t max = 60) {
  static constexpr char kHex[] = "0123456789abcdef";
  std::string out;
  for (const char ch : text.substr(0, max)) {
    const auto c = static_cast<unsigned char>(ch);
    if (c < 0x20 || c == 0x7F) {
      out += "\\x";
      out += kHex[c >> 4];
      out += kHex[c & 0xF];
    } else {
      out += ch;
    }
  }
  if (text.size() > max) out += "... (" + std::to_string(text.size()) + " bytes)";
  return out;
}

}  // namespace koop
