#include "tools/bench/harness.hpp"

#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdio>
#include <mutex>

#include <fmt/format.h>

#include "koop/core/atomic_file.hpp"
#include "koop/core/error.hpp"

namespace koop::bench {

namespace {

/// Collects runs instead of printing them.
class Collector : public benchmark::BenchmarkReporter {
 public:
  bool ReportContext(const Context&) override { return true; }
  void ReportRuns(const std::vector<Run>& runs) override {
    for (const Run& r : runs) {
      if (r.error_occurred || r.run_type != Run::RT_Iteration) continue;
      Measurement m;
      m.ns = r.GetAdjustedRealTime() * multiplier(r.time_unit);
      m.iterations = static_cast<double>(r.iterations);
      for (const auto& [k, c] : r.counters) m.counters[k] = c.value;
      results[r.benchmark_name()] = m;
    }
  }
  std::map<std::string, Measurement> results;

 private:
  static double multiplier(benchmark::TimeUnit u) {
    switch (u) {
      case benchmark::kNanosecond: return 1;
      case benchmark::kMicrosecond: return 1e3;
      case benchmark::kMillisecond: return 1e6;
      case benchmark::kSecond: return 1e9;
    }
    return 1;
  }
};

}  // namespace

std::map<std::string, Measurement> run_registered(const std::string& regex, double min_time) {
  static std::once_flag init;
  std::call_once(init, [min_time] {
    std::string flag = fmt::format("--benchmark_min_time={}", min_time);
    std::string prog = "koop";
    char* argv[] = {prog.data(), flag.data(), nullptr};
    int argc = 2;
    benchmark::Initialize(&argc, argv);
  });
  Collector c;
  benchmark::RunSpecifiedBenchmarks(&c, regex);
  return c.results;
}

JsonField num(std::string key, double v) {
  return {std::move(key), std::isfinite(v) ? fmt::format("{:.6g}", v) : "null"};
}

JsonField str(std::string key, const std::string& v) {
  std::string out = "\"";
  for (char ch : v) {
    if (ch == '"' || ch == '\\') out += '\\';
    if (static_cast<unsigned char>(ch) < 0x20) {
      out += fmt::format("\\u{:04x}", static_cast<unsigned>(ch));
      continue;
    }
    out += ch;
  }
  return {std::move(key), out + "\""};
}

std::regex case_filter(const SuiteOptions& o, const std::string& suite) {
  try {
    return std::regex(o.filter.empty() ? ".*" : o.filter);
  } catch (const std::regex_error&) {
    throw Error(fmt::format("bench {}: --filter '{}' is not a valid regular expression", suite, o.filter));
  }
}

void write_json(const std::string& path, const std::vector<std::vector<JsonField>>& records) {
  std::string out = "[\n";
  for (std::size_t i = 0; i < records.size(); ++i) {
    out += "  {";
    for (std::size_t k = 0; k < records[i].size(); ++k)
      out += fmt::format("{}\"{}\": {}", k ? ", " : "", records[i][k].key, records[i][k].text);
    out += i + 1 < records.size() ? "},\n" : "}\n";
  }
  write_file_atomically(path, out + "]\n");
}

}  // namespace koop::bench
