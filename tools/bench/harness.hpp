#pragma once
// What every `koop bench SUITE` shares: the options, a Google Benchmark run that hands back the measured
// figures instead of printing them, and table/JSON output.

#include <functional>
#include <map>
#include <regex>
#include <string>
#include <vector>

#include "koop/core/clock.hpp"

namespace koop::bench {

/// Options common to all suites.
struct SuiteOptions {
  std::string json_path;  ///< write the suite's figures here as a JSON list ("" = no file)
  std::string filter;     ///< regular expression on case names ("" = all)
  double min_time = 0.3;  ///< seconds Google Benchmark spends on each case at least
  bool torch = false;     ///< also run the PyTorch side where a suite has one
};

/// One Google Benchmark run's result.
struct Measurement {
  double ns = 0;                          ///< real time per iteration, nanoseconds
  double iterations = 0;
  std::map<std::string, double> counters;  ///< user counters (rates are already per second)
};

/// The suite's --filter as a regex (all cases when empty); throws koop::Error naming the suite if it is malformed.
std::regex case_filter(const SuiteOptions& o, const std::string& suite);

/// Runs the registered benchmarks whose names match `regex` and returns name -> measurement.
std::map<std::string, Measurement> run_registered(const std::string& regex, double min_time);

/// A JSON value for the flat records suites write: a number or a string.
struct JsonField {
  std::string key;
  std::string text;  ///< already-encoded JSON (a number, or a quoted string)
};
/// A number field (non-finite numbers are written as null).
JsonField num(std::string key, double v);
/// A string field, escaped.
JsonField str(std::string key, const std::string& v);

/// Writes records as a JSON list of flat objects, atomically (temp file + rename). Throws koop::Error on failure.
void write_json(const std::string& path, const std::vector<std::vector<JsonField>>& records);

/// A bench suite: `koop bench NAME`.
struct Suite {
  std::string name;
  std::string description;
  std::function<int(const SuiteOptions&)> run;  ///< returns the process exit status
};

/// Every suite, in the order `koop bench --list` shows them.
std::vector<Suite> suites();

}  // namespace koop::bench
