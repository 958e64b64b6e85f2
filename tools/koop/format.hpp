#pragma once
// Small formatting helpers for the command line: durations, SI-suffixed counts, lists.

#include <cmath>
#include <string>
#include <vector>

#include <fmt/format.h>

namespace koop::cli {

/// 3m05s, 1h02m, 12.3s.
inline std::string duration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "-";
  if (seconds < 60) return fmt::format("{:.1f}s", seconds);
  const auto s = static_cast<long>(seconds);
  if (s < 3600) return fmt::format("{}m{:02}s", s / 60, s % 60);
  return fmt::format("{}h{:02}m", s / 3600, (s % 3600) / 60);
}

/// 950, 12.3k, 4.56M.
inline std::string si(double v) {
  if (!std::isfinite(v)) return "-";
  if (std::abs(v) >= 1e6) return fmt::format("{:.2f}M", v / 1e6);
  if (std::abs(v) >= 1e3) return fmt::format("{:.1f}k", v / 1e3);
  return fmt::format("{:.0f}", v);
}

/// "a, b, c".
inline std::string join(const std::vector<std::string>& items) {
  std::string out;
  for (const std::string& s : items) out += (out.empty() ? "" : ", ") + s;
  return out;
}

}  // namespace koop::cli
