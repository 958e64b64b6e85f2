#pragma once
// The numbers behind a learning curve: a metrics table read from CSV, curves from two of its columns, moving
// averages, and several seeds' curves combined into a mean with a band.

#include <string>
#include <vector>

namespace koop::draw {

/// A CSV table of numbers by column; an empty cell is NaN (a metric with no value in that row).
struct Table {
  std::vector<std::string> columns;
  std::vector<std::vector<double>> values;  ///< values[c][row]

  /// The values of column `name`, or null if the table has no such column.
  const std::vector<double>* column(const std::string& name) const;
};

/// Reads a CSV file whose first line names the columns. A last line without its newline (a row still being
/// written by a running trainer) is left out. Throws koop::Error naming the file (and line) if it cannot be
/// read, is empty, or has a non-numeric cell or a row of the wrong length.
Table read_csv(const std::string& path);

/// Points of a curve in x order.
struct Curve {
  std::vector<double> x, y;
};

/// The points (x[i], y[i]) where both are finite, sorted by x.
Curve finite_points(const std::vector<double>& x, const std::vector<double>& y);

/// Each y replaced by the mean of itself and the up to window - 1 points before it (window <= 1: unchanged).
Curve moving_average(const Curve& c, int window);

/// What the band around a mean of several curves shows.
enum class Spread {
  MinMax,  ///< from the lowest to the highest curve
  Std,     ///< mean plus and minus one standard deviation
};

/// A mean curve with a band, on one x grid.
struct BandCurve {
  std::vector<double> x, mean, low, high;
};

/// Combines curves on the x range they all cover: each is interpolated linearly onto the union of their x
/// values there (thinned to at most max_points), then averaged. Empty if the curves do not overlap.
BandCurve combine(const std::vector<Curve>& curves, Spread spread, std::size_t max_points = 1000);

}  // namespace koop::draw
