#include "tools/draw/curves.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <sstream>

#include "koop/core/error.hpp"

namespace koop::draw {

namespace {

std::vector<std::string> split_commas(const std::string& line) {
  std::vector<std::string> cells;
  std::size_t start = 0;
  for (;;) {
    const std::size_t comma = line.find(',', start);
    cells.push_back(line.substr(start, comma == std::string::npos ? std::string::npos : comma - start));
    if (comma == std::string::npos) return cells;
    start = comma + 1;
  }
}

/// The number in `cell` (NaN if empty); false if it is not a number.
bool parse_cell(const std::string& cell, double& out) {
  if (cell.empty()) {
    out = NAN;
    return true;
  }
  const auto [end, ec] = std::from_chars(cell.data(), cell.data() + cell.size(), out);
  return ec == std::errc() && end == cell.data() + cell.size();
}

/// y of the piecewise-linear curve c at x, for x within c's range.
double interpolate(const Curve& c, double x) {
  const auto it = std::lower_bound(c.x.begin(), c.x.end(), x);
  if (it == c.x.end()) return c.y.back();
  const auto i = static_cast<std::size_t>(it - c.x.begin());
  if (i == 0 || *it == x) return c.y[i];
  const double t = (x - c.x[i - 1]) / (c.x[i] - c.x[i - 1]);
  return c.y[i - 1] + t * (c.y[i] - c.y[i - 1]);
}

}  // namespace

const std::vector<double>* Table::column(const std::string& name) const {
  const auto it = std::find(columns.begin(), columns.end(), name);
  return it == columns.end() ? nullptr : &values[static_cast<std::size_t>(it - columns.begin())];
}

Table read_csv(const std::string& path) {
  // Checked before opening: a FIFO would block the open, a device would read forever.
  std::error_code ec;
  if (std::filesystem::exists(path, ec) && !std::filesystem::is_regular_file(path, ec))
    throw Error(path + ": not a regular file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("cannot read " + path);
  std::stringstream buffer;
  buffer << in.rdbuf();
  const std::string text = buffer.str();
  Table t;
  std::size_t start = 0;
  int line_number = 0;
  while (start < text.size()) {
    const std::size_t end = text.find('\n', start);
    if (end == std::string::npos) break;  // an unfinished last row
    std::string line = text.substr(start, end - start);
    start = end + 1;
    ++line_number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line_number == 1) {
      t.columns = split_commas(line);
      t.values.resize(t.columns.size());
      continue;
    }
    if (line.empty()) continue;
    const std::vector<std::string> cells = split_commas(line);
    if (cells.size() != t.columns.size())
      throw Error(path + ":" + std::to_string(line_number) + ": " + std::to_string(cells.size()) +
                  " cells, the header has " + std::to_string(t.columns.size()));
    for (std::size_t c = 0; c < cells.size(); ++c) {
      double v = 0;
      if (!parse_cell(cells[c], v))
        throw Error(path + ":" + std::to_string(line_number) + ": '" + cells[c] + "' in column " + t.columns[c] +
                    " is not a number");
      t.values[c].push_back(v);
    }
  }
  if (t.columns.empty() || (t.columns.size() == 1 && t.columns[0].empty()))
    throw Error(path + " is empty (no header line)");
  return t;
}

Curve finite_points(const std::vector<double>& x, const std::vector<double>& y) {
  std::vector<std::size_t> keep;
  for (std::size_t i = 0; i < std::min(x.size(), y.size()); ++i)
    if (std::isfinite(x[i]) && std::isfinite(y[i])) keep.push_back(i);
  std::stable_sort(keep.begin(), keep.end(), [&](std::size_t a, std::size_t b) { return x[a] < x[b]; });
  Curve c;
  for (std::size_t i : keep) {
    c.x.push_back(x[i]);
    c.y.push_back(y[i]);
  }
  return c;
}

Curve moving_average(const Curve& c, int window) {
  if (window <= 1) return c;
  Curve out{c.x, std::vector<double>(c.y.size())};
  const auto w = static_cast<std::size_t>(window);
  double sum = 0;
  for (std::size_t i = 0; i < c.y.size(); ++i) {
    sum += c.y[i];
    if (i >= w) sum -= c.y[i - w];
    out.y[i] = sum / static_cast<double>(std::min(i + 1, w));
  }
  return out;
}

BandCurve combine(const std::vector<Curve>& curves, Spread spread, std::size_t max_points) {
  BandCurve b;
  if (curves.empty()) return b;
  double lo = -INFINITY, hi = INFINITY;
  for (const Curve& c : curves) {
    if (c.x.empty()) return b;
    lo = std::max(lo, c.x.front());
    hi = std::min(hi, c.x.back());
  }
  if (lo > hi) return b;
  std::vector<double> grid;
  for (const Curve& c : curves)
    for (double x : c.x)
      if (x >= lo && x <= hi) grid.push_back(x);
  std::sort(grid.begin(), grid.end());
  grid.erase(std::unique(grid.begin(), grid.end()), grid.end());
  if (grid.size() > max_points && max_points >= 2) {
    std::vector<double> thinned;
    for (std::size_t k = 0; k < max_points; ++k) thinned.push_back(grid[k * (grid.size() - 1) / (max_points - 1)]);
    grid = std::move(thinned);
  }
  const double n = static_cast<double>(curves.size());
  for (double x : grid) {
    std::vector<double> ys;
    for (const Curve& c : curves) ys.push_back(interpolate(c, x));
    const double mean = std::accumulate(ys.begin(), ys.end(), 0.0) / n;
    double low = *std::min_element(ys.begin(), ys.end()), high = *std::max_element(ys.begin(), ys.end());
    if (spread == Spread::Std) {
      double sq = 0;
      for (double y : ys) sq += (y - mean) * (y - mean);
      const double sd = std::sqrt(sq / n);
      low = mean - sd;
      high = mean + sd;
    }
    b.x.push_back(x);
    b.mean.push_back(mean);
    b.low.push_back(low);
    b.high.push_back(high);
  }
  return b;
}

}  // namespace koop::draw
