#include "tools/draw/ticks.hpp"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

namespace koop::draw {

namespace {

/// The smallest 1-2-5 step not below `raw` (raw > 0): 1.5 -> 2, 2 -> 2, 3 -> 5, 7 -> 10.
double step_at_least(double raw) {
  const double magnitude = std::pow(10.0, std::floor(std::log10(raw)));
  const double mantissa = raw / magnitude;
  for (double m : {1.0, 2.0, 5.0})
    if (mantissa <= m * (1 + 1e-9)) return m * magnitude;
  return 10 * magnitude;
}

/// Decimals needed to tell ticks `step` apart: 0 for steps of 1 and more, 1 for 0.5 or 0.1, and so on.
int decimals_for(double step) { return std::max(0, static_cast<int>(-std::floor(std::log10(step) + 1e-9))); }

}  // namespace

Ticks nice_ticks(double lo, double hi, int target) {
  if (!std::isfinite(lo) || !std::isfinite(hi)) lo = 0, hi = 1;
  if (lo > hi) std::swap(lo, hi);
  if (hi - lo <= 1e-12 * std::max(1.0, std::abs(hi))) {
    // One value: show a small range around it.
    const double pad = lo == 0 ? 1 : std::abs(lo) * 0.1;
    lo -= pad;
    hi += pad;
  }
  Ticks t;
  // The finest 1-2-5 step whose widened range keeps within the target count of intervals.
  t.step = step_at_least((hi - lo) / std::max(1, target));
  for (;;) {
    t.lo = std::floor(lo / t.step + 1e-9) * t.step;
    t.hi = std::ceil(hi / t.step - 1e-9) * t.step;
    if (std::lround((t.hi - t.lo) / t.step) <= std::max(1, target)) break;
    t.step = step_at_least(t.step * 1.5);
  }
  const long count = std::lround((t.hi - t.lo) / t.step);
  for (long i = 0; i <= count; ++i) {
    double v = t.lo + static_cast<double>(i) * t.step;
    if (std::abs(v) < t.step * 1e-9) v = 0;  // no "-0" from rounding
    t.values.push_back(v);
  }
  return t;
}

Ticks decade_ticks(double lo, double hi, int target) {
  Ticks t = nice_ticks(lo, hi, target);
  if (t.step >= 1) return t;
  // Finer than a decade: widen to whole decades, one tick each.
  t.step = 1;
  t.lo = std::floor(std::min(lo, hi) + 1e-9);
  t.hi = std::max(t.lo + 1, std::ceil(std::max(lo, hi) - 1e-9));
  t.values.clear();
  for (double v = t.lo; v <= t.hi + 1e-9; v += 1) t.values.push_back(v);
  return t;
}

std::string tick_label(double value, double step, TickStyle style) {
  if (style == TickStyle::Log10) return fmt::format("{:g}", std::pow(10.0, value));
  if (std::abs(value) < step * 1e-9) return "0";
  double divisor = 1;
  const char* suffix = "";
  if (style == TickStyle::Si) {
    const double size = std::max(std::abs(value), step);
    if (size >= 1e9) divisor = 1e9, suffix = "G";
    else if (size >= 1e6) divisor = 1e6, suffix = "M";
    else if (size >= 1e3) divisor = 1e3, suffix = "k";
  }
  std::string digits = fmt::format("{:.{}f}", std::abs(value) / divisor, decimals_for(step / divisor));
  if (style == TickStyle::Si && digits.find('.') != std::string::npos) {
    // 1M rather than 1.0M next to 1.5M: a suffixed count reads best without trailing zeros.
    digits.erase(digits.find_last_not_of('0') + 1);
    if (digits.back() == '.') digits.pop_back();
  }
  // A real minus sign (U+2212): the hyphen reads as a dash next to the axis.
  return (value < 0 ? "\u2212" : "") + digits + suffix;
}

}  // namespace koop::draw
