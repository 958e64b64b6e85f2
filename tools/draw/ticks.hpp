#pragma once
// Axis ticks at 1-2-5 steps and their labels, so an axis reads 0, 200k, 400k rather than 0, 187k, 374k.

#include <string>
#include <vector>

namespace koop::draw {

/// An axis range widened to whole tick steps, and the ticks in it.
struct Ticks {
  double lo = 0, hi = 1;       ///< the axis range: multiples of step around the data
  double step = 1;             ///< 1, 2 or 5 times a power of ten
  std::vector<double> values;  ///< lo, lo + step, ..., hi
};

/// How tick values are written.
enum class TickStyle {
  Plain,  ///< 0, 0.5, 1, -250
  Si,     ///< 0, 500k, 1M, 1.5M (counts such as env steps)
  Log10,  ///< the axis holds log10 of the data: ticks at whole powers of ten, labelled 0.01, 1, 100
};

/// Ticks covering [lo, hi] in at most `target` intervals at the finest 1-2-5 step that allows; a degenerate or
/// reversed range is widened.
Ticks nice_ticks(double lo, double hi, int target = 8);

/// Ticks at whole powers of ten covering [lo, hi] (log10 values); with many decades, every 2nd, 5th or 10th one.
Ticks decade_ticks(double lo, double hi, int target = 8);

/// The label of tick `value` on an axis whose ticks are `step` apart: as few decimals as the step needs.
std::string tick_label(double value, double step, TickStyle style);

}  // namespace koop::draw
