#pragma once
// Numeric command-line flags read exactly: text that is not a number of the flag's type within its range is refused
// in one line that names the flag and a range a person can read. Never clamped, and never echoed at length.

#include <CLI/CLI.hpp>

#include <charconv>
#include <cmath>
#include <limits>
#include <string>
#include <system_error>
#include <type_traits>
#include <utility>

#include <fmt/format.h>

#include "koop/core/text.hpp"

namespace koop::cli {

/// The range of a numeric flag: [lo, hi], or (lo, hi] with `above_lo`.
template <class T>
struct FlagRange {
  T lo, hi;
  bool above_lo = false;
};

/// "a whole number in [1, 256]", "a number in (0, 1000]".
template <class T>
std::string range_text(const FlagRange<T>& r) {
  if constexpr (std::is_integral_v<T>) return fmt::format("a whole number in [{}, {}]", r.lo, r.hi);
  else return fmt::format("a number in {}{:g}, {:g}]", r.above_lo ? "(" : "[", r.lo, r.hi);
}

/// `text` as a T within `range`; throws CLI::ValidationError naming `flag` for anything else (overflow included).
template <class T>
T parse_flag_number(const std::string& flag, const std::string& text, const FlagRange<T>& range) {
  T v{};
  const char* end = text.data() + text.size();
  const auto [stop, ec] = std::from_chars(text.data(), end, v);
  bool ok = !text.empty() && ec == std::errc() && stop == end;
  if constexpr (std::is_floating_point_v<T>) ok = ok && std::isfinite(v);
  ok = ok && (range.above_lo ? v > range.lo : v >= range.lo) && v <= range.hi;
  if (!ok) throw CLI::ValidationError(fmt::format("{} {}: must be {}", flag, shown(text, 40), range_text(range)));
  return v;
}

/// Adds the option `names` ("--seed", "-j,--jobs") that reads one number into `target` within `range`.
template <class T>
CLI::Option* add_number(CLI::App* app, const std::string& names, T& target, std::type_identity_t<FlagRange<T>> range,
                        const std::string& help) {
  const std::string flag = names.substr(names.rfind(',') + 1);  // the long name, for the message
  return app
      ->add_option_function<std::string>(
          names, [&target, flag, range](const std::string& text) { target = parse_flag_number(flag, text, range); },
          help)
      ->type_name(std::is_integral_v<T> ? "INT" : "NUMBER");
}

}  // namespace koop::cli

namespace koop::cli {

/// Adds the option `names` that reads one number into `target`, from `lo` up to the largest its type holds.
template <class T>
CLI::Option* add_number(CLI::App* app, const std::string& names, T& target, std::type_identity_t<T> lo,
                        const std::string& help) {
  return add_number(app, names, target, FlagRange<T>{lo, std::numeric_limits<T>::max()}, help);
}

}  // namespace koop::cli
